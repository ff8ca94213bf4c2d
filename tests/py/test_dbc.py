"""The DBC files as other tools see them."""
import subprocess
import sys
import warnings

import cantools
import pytest

from conftest import is_diag

DBCS = ["vehicle.dbc", "io.dbc"]


@pytest.mark.parametrize("name", DBCS)
def test_cantools_dump_has_no_warnings(root, name):
    r = subprocess.run([sys.executable, "-W", "error", "-m", "cantools", "dump", str(root / "dbc" / name)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "warn" not in r.stderr.lower(), r.stderr
    assert "Cycle time" in r.stdout


@pytest.mark.parametrize("name", DBCS)
def test_every_message_complete(root, name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        db = cantools.database.load_file(str(root / "dbc" / name), strict=True)
    assert db.buses[0].baudrate == 500000
    for m in db.messages:
        assert len(m.senders) == 1, m.name
        if is_diag(m):
            # ISO-TP frames, padded: 8 bytes, sent when a tester asks.
            assert m.cycle_time is None and m.send_type == "NoMsgSendType" and m.length == 8, m.name
        else:
            assert m.cycle_time and m.cycle_time > 0, m.name
        assert m.comment, m.name
        for s in m.signals:
            assert s.comment, (m.name, s.name)
            assert s.minimum is not None and s.maximum is not None, (m.name, s.name)
            if s.length == 1:
                assert s.choices, (m.name, s.name)


def test_golden_vectors_are_current(root):
    r = subprocess.run([sys.executable, str(root / "scripts" / "golden.py"), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
