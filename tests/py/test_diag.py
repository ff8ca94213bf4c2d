"""Diagnostics over vcan as a workshop sees it: udsoncan over can-isotp's transport logic
(tests/vcan/uds_client.py) against the ECU binaries, isotpdump and cantools on the same
traffic. The in-process half (every refusal, S3, the fuzz, the application unchanged) is
tests/tests/diag.rs."""
import json
import re
import warnings

import can
import cantools
import pytest

from conftest import checks_of
from test_vcan import in_guest_retried

VIN = "LEHB2018PHEV00001"
# ISO 14229-1 D.2 status bits.
TF, TFTOC, PDTC, CDTC, TNCSLC, TFSLC = 0x01, 0x02, 0x04, 0x08, 0x10, 0x20
LOST_MCU = 0xC11087  # U0110-87, docs/diagnostics.md


@pytest.fixture(scope="module")
def diag(root, tmp_path_factory):
    return in_guest_retried(checks_of(globals(), "diag", root=root), root, tmp_path_factory, "vcan-diag", "diag.sh",
                            ["vcu", "hcu", "mcu", "rig", "canio"], 600)


def results(out, phase):
    rows = json.loads((out / f"{phase}.json").read_text())
    return {(r["ecu"], r["what"]): r for r in rows}


def test_the_tester_ran_and_every_ecu_stopped_cleanly(diag):
    assert (diag / "client.exit").read_text().split() == ["services", "exit", "0", "dtcs", "exit", "0",
                                                          "routine", "exit", "0"]
    assert (diag / "stop.exit").read_text().strip() == "exit statuses ok: 0"


def test_every_ecu_answers_each_service_with_the_standards_answer(diag):
    r = results(diag, "services")
    for ecu in ["VCU", "HCU", "MCU"]:
        ident = r[(ecu, "identification")]
        assert ident["ok"], ident
        assert ident["value"]["0xf190"] == VIN
        assert ident["value"]["0xf18c"] == f"EHB-{ecu}-0001"
        assert ident["value"]["0xf186"] == [1], "default session"
        assert r[(ecu, "live")]["ok"], r[(ecu, "live")]
        assert r[(ecu, "unknown DID")]["nrc"] == 0x31
        assert r[(ecu, "tester present")]["ok"]
        assert r[(ecu, "programming session")]["nrc"] == 0x12
        assert r[(ecu, "communication control in default session")]["nrc"] == 0x7F
        assert r[(ecu, "extended session")]["ok"]
        assert r[(ecu, "session now")]["value"] == [3]
        assert r[(ecu, "dtc setting off")]["ok"] and r[(ecu, "dtc setting on")]["ok"]
        supported = r[(ecu, "supported dtcs")]["value"]
        assert len(supported) >= 8, supported
        assert r[(ecu, "dtc count")]["ok"]
        assert r[(ecu, "default session")]["ok"]
    # Live values in their units (docs/diagnostics.md): the car brakes from 60 km/h.
    hcu = r[("HCU", "live")]["value"]
    assert len(hcu["0x201"]) == 4 and all(0 <= p <= 2000 for p in hcu["0x201"]), hcu  # 0.01 MPa
    assert 0 < hcu["0x203"][0] <= 6100, hcu  # reference speed, 0.01 km/h
    mcu = r[("MCU", "live")]["value"]
    assert len(mcu["0x301"]) == 2 and len(mcu["0x302"]) == 2, mcu
    # Every DTC the VCU supports names a sender it reads: U0110 (MCU) among them.
    assert any(d == LOST_MCU for d, _ in r[("VCU", "supported dtcs")]["value"])
    assert not any(d == LOST_MCU for d, _ in r[("HCU", "supported dtcs")]["value"]), "the HCU reads no MCU message"


def test_a_hard_reset_restarts_the_hcu_which_answers_again(diag):
    r = results(diag, "services")
    assert r[("HCU", "hard reset")]["ok"]
    assert r[("HCU", "session after reset")]["value"] == [1]
    assert "ECU reset by the tester" in (diag / "hcu.stderr").read_text()


def test_security_access_with_an_independent_cmac_then_a_checked_calibration_write(diag):
    """udsoncan unlocks with the key pycryptodome computes (AES-128-CMAC of the seed under
    keys/dev.toml's MCU key): the project's crypto against another implementation."""
    r = results(diag, "services")
    assert r[("MCU", "write locked")]["nrc"] == 0x33
    assert r[("MCU", "wrong key")]["nrc"] == 0x24, "a key with no seed asked for"
    assert r[("MCU", "unlock")]["ok"], r[("MCU", "unlock")]
    assert r[("MCU", "write out of range")]["nrc"] == 0x31
    assert r[("MCU", "write")]["ok"]
    assert r[("MCU", "read back")]["value"] == [100.0]


def test_communication_control_silences_the_mcu_and_the_vcu_sees_it(root, diag):
    r = results(diag, "services")
    assert r[("MCU", "disable tx")]["ok"] and r[("MCU", "enable tx")]["ok"]
    db = cantools.database.load_file(str(root / "dbc" / "vehicle.dbc"))
    status = db.get_message_by_name("MCU_Status").frame_id
    times = [f.timestamp for f in can.CanutilsLogReader(str(diag / "diag-vcan0.log"))
             if f.arbitration_id == status and not f.is_extended_id]
    gaps = [b - a for a, b in zip(times, times[1:])]
    # About a second without MCU_Status (the tester's sleep between the two requests),
    # and the MCU's later kill: two long gaps at most, one of them 0.8..1.6 s.
    assert any(0.8 <= g <= 1.6 for g in gaps), sorted(gaps)[-3:]
    assert "MCU_Status" in (diag / "vcu.stderr").read_text()


def test_the_mcu_killed_is_a_confirmed_dtc_with_its_snapshot_cleared_and_detected_again(diag):
    r = results(diag, "dtcs")
    stored = dict(map(tuple, r[("VCU", "dtcs by mask")]["value"]))
    # Failing since the kill 1.5 s before: failed, this cycle, pending, confirmed (1 s).
    assert stored[LOST_MCU] & (TF | TFTOC | PDTC | CDTC | TFSLC) == TF | TFTOC | PDTC | CDTC | TFSLC, hex(stored[LOST_MCU])
    snap = {did: v[0] for _, did, v in r[("VCU", "snapshot")]["value"]}
    assert snap["0xdd00"] > 100, snap  # the latest failure: the kill, after 1 s of running (0.01 s)
    assert snap["0xdd01"] != 0xFFFF and snap["0xdd02"] != 0xFFFF, "speed and pedal known to the VCU"
    ext = dict(r[("VCU", "extended data")]["value"])
    assert int(ext[1], 16) >= 1, ext  # occurrences
    assert r[("VCU", "clear")]["ok"]
    after = dict(map(tuple, r[("VCU", "dtcs after clear")]["value"]))
    # The MCU is still gone: detected again, not yet confirmed.
    assert after[LOST_MCU] & (TF | PDTC) == TF | PDTC and not after[LOST_MCU] & CDTC, hex(after[LOST_MCU])
    # 0.3 s after the clear nothing is confirmed (that takes 1 s of failing); a stall of
    # the guest may have failed another input's test meanwhile, which is real.
    assert not any(s & CDTC for s in after.values()), after
    assert r[("VCU", "unknown group")]["nrc"] == 0x31


def test_isotpdump_decodes_the_traffic(diag):
    text = (diag / "isotpdump.txt").read_text()
    assert "[SRQ] ReadDataByIdentifier" in text and "[PSR] ReadDataByIdentifier" in text, text[:2000]
    assert "[FC]" in text and "[CF]" in text, "multi-frame both ways"
    assert "[NRC]" in text


def test_the_diagnostic_frames_decode_with_the_dbc(root, diag):
    db = cantools.database.load_file(str(root / "dbc" / "vehicle.dbc"))
    diag_ids = {m.frame_id: m for m in db.messages if re.search(r"Diag", m.name)}
    n = 0
    for f in can.CanutilsLogReader(str(diag / "diag-vcan0.log")):
        if f.arbitration_id in diag_ids and not f.is_extended_id:
            d = db.decode_message(f.arbitration_id, bytes(f.data), decode_choices=False)
            assert d["Pci"] == f.data[0]
            n += 1
    assert n > 100, n


def test_the_hcus_valve_and_pump_test_at_standstill_and_refused_while_moving(diag):
    """0x31 on the HCU: refused (0x22) while the car brakes from 60 km/h; once it stands,
    run on the plant's hydraulics with 0x78 meanwhile (udsoncan waits P2*), each wheel
    built towards 3 MPa and dumped (docs/diagnostics.md)."""
    assert results(diag, "services")[("HCU", "valve test moving")]["nrc"] == 0x22
    r = results(diag, "routine")
    assert r[("HCU", "standing")]["value"][0] < 50, r[("HCU", "standing")]
    test = r[("HCU", "valve test")]
    if test.get("attempt") == 2:
        warnings.warn("VALVE TEST RUN TWICE: the first run aborted (0x10: wheel pressures lost for 0.1 s or five times in one phase, stalls)")
    assert test["ok"], test
    rec = bytes.fromhex(test["value"])
    assert len(rec) == 21
    for w in range(4):
        built = int.from_bytes(rec[5 * w:5 * w + 2], "big") * 0.01
        dumped = int.from_bytes(rec[5 * w + 2:5 * w + 4], "big") * 0.01
        # In real time the controller has the same 0.4 s as in process (3.0 MPa there, and
        # 2.94-3.05 in most runs in User-Mode Linux), but a valve command late on the bus is
        # the previous one repeated for another period, and an open inlet raises a rear
        # caliper by ~5 MPa in 5 ms (hcu::abs::AbsParams::boost_step_mpa's note); nothing at
        # standstill takes that back: 3.73, 3.88, 4.57 MPa seen (3 of ~16 runs, 2026-12-25).
        # Bound: the target plus one such pulse, below the 11 MPa of a build that never
        # closed the inlet (the regulating valve, Table 2). The in-process test holds 3.5.
        assert 2.0 <= built <= 8.0 and dumped <= 0.3 and rec[5 * w + 4] == 0, (w, built, dumped)
    assert rec[20] == 0
    assert r[("HCU", "valve test result")]["value"] == test["value"]


def test_the_diag_command_prints_answers_decoded_and_says_so_in_its_exit_status(diag):
    assert (diag / "diag.exit").read_text().split() == ["diag-vin", "exit", "0", "diag-nrc", "exit", "3",
                                                        "diag-write", "exit", "0"]
    vin = (diag / "diag-vin.txt").read_text()
    assert "> 22 F1 90" in vin and "positive: ReadDataByIdentifier" in vin and VIN in vin, vin
    nrc = (diag / "diag-nrc.txt").read_text()
    assert "negative: ReadDataByIdentifier 31 requestOutOfRange" in nrc, nrc
    write = (diag / "diag-write.txt").read_text()
    # Extended session, seed, key, the write, the read back (100.0 = 42 C8 00 00).
    assert "< 67 02" in write and "< 6E 04 00" in write and "< 62 04 00 42 C8 00 00" in write, write
