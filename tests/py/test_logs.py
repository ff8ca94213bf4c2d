"""The in-process bus.log with the CAN tools our users convert logs with."""
import shutil
import subprocess

import pytest

from conftest import ROOT, cargo_run


@pytest.fixture(scope="module")
def bus_log(tmp_path_factory):
    out = tmp_path_factory.mktemp("log")
    cargo_run("--release", "--bin", "plant", "--", "run", str(ROOT / "scenarios" / "constant-strength.toml"),
              "--out", str(out / "run"))
    return out / "run" / "bus.log"


def test_a_virtual_time_log_starts_on_a_real_date(bus_log):
    """Virtual time 0 is 2018-01-01T00:00:00Z in the log (runtime::candump::VIRTUAL_EPOCH_US)."""
    first = bus_log.read_text().splitlines()[0]
    assert first.startswith("(1514764800.000000) "), first


@pytest.mark.skipif(shutil.which("log2asc") is None, reason="log2asc (can-utils) is not installed")
def test_log2asc_writes_one_header_for_the_whole_log(bus_log, tmp_path):
    """log2asc, the usual route to CANalyzer and SavvyCAN, starts a new header at every
    jump in time; a log whose timestamps started at 1970 got 2,326 of them."""
    asc = tmp_path / "bus.asc"
    subprocess.run(["log2asc", "-I", str(bus_log), "-O", str(asc), "vcan0", "vcan1"], check=True)
    text = asc.read_text()
    assert text.count("\ndate ") + text.startswith("date ") == 1, text[:400]
    assert text.startswith("date Mon Jan  1 00:00:00 2018")
    frames = sum(1 for line in text.splitlines() if " Rx " in line)
    assert frames == len(bus_log.read_text().splitlines())
