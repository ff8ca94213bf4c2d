"""A workshop tester against the emulated ECUs over SocketCAN: udsoncan over can-isotp's
pure-Python transport (python-can, CAN_RAW), as a user would connect one.

    python3 uds_client.py PHASE OUT.json

PHASE "services": every service on every ECU, positive and negative (the HCU's valve
test refused while the car moves); "dtcs": the fault memory after the MCU was killed,
cleared and read again; "routine": the HCU's valve and pump test once the car stands. Each exchange is a JSON object
in OUT.json's list: ecu, what, ok (positive), nrc, value. Checked by tests/py/test_diag.py.
"""
import json
import os
import sys
import time

import can
import isotp
import tomllib
from Crypto.Cipher import AES
from Crypto.Hash import CMAC
import udsoncan
from udsoncan import Dtc
from udsoncan.client import Client
from udsoncan.connections import BaseConnection
from udsoncan.exceptions import NegativeResponseException, TimeoutException
from udsoncan.services import (CommunicationControl, ControlDTCSetting, DiagnosticSessionControl,
                               ECUReset, ReadDTCInformation)

# docs/diagnostics.md: physical request, response = request + 8.
ECUS = {"VCU": 0x7E0, "HCU": 0x7E1, "MCU": 0x7E2}
DIDS = {
    0xF190: udsoncan.AsciiCodec(17),
    0xF18C: udsoncan.AsciiCodec(12),
    0xF187: udsoncan.AsciiCodec(10),
    0xF195: udsoncan.AsciiCodec(5),
    0xF186: ">B",
    0x0101: ">B", 0x0102: ">H", 0x0103: ">HHHH", 0x0104: ">H",
    0x0201: ">HHHH", 0x0202: ">BBBB", 0x0203: ">H", 0x0204: ">B", 0x0205: ">HHHH",
    0x0301: ">hh", 0x0302: ">HH", 0x0303: ">B",
    0xDD00: ">H", 0xDD01: ">H", 0xDD02: ">H",
    0x1234: ">B",  # no ECU has it: asked to see the refusal
    0x0400: ">f",  # the MCU's first calibration field, front_peak_torque_nm (docs/diagnostics.md)
}
LIVE = {"VCU": [0x0101, 0x0102, 0x0103, 0x0104], "HCU": [0x0201, 0x0202, 0x0203, 0x0204, 0x0205],
        "MCU": [0x0301, 0x0302, 0x0303]}


class Connection(BaseConnection):
    """udsoncan over can-isotp's transport logic, driven in the caller's thread: a request is
    sent and its answer awaited in one loop of `process` (can-isotp's threaded stacks lost
    a quick first frame in User-Mode Linux's one slow CPU). Only the ECU's response ID is
    received (a kernel filter)."""

    def __init__(self, bus, ecu):
        BaseConnection.__init__(self, ecu)
        self.bus = bus
        rx = ECUS[ecu] + 8
        bus.set_filters([{"can_id": rx, "can_mask": 0x7FF, "extended": False}])
        addr = isotp.Address(isotp.AddressingMode.Normal_11bits, txid=ECUS[ecu], rxid=rx)
        # Padded to 8 bytes, as the DBC's diagnostic messages are.
        self.layer = isotp.TransportLayerLogic(rxfn=self._rx, txfn=self._tx, address=addr,
                                               params={"tx_padding": 0xCC, "tx_data_min_length": 8})
        self.opened = False

    def _rx(self, timeout):
        m = self.bus.recv(timeout)
        if m is None or m.is_error_frame or m.is_remote_frame:
            return None
        return isotp.CanMessage(arbitration_id=m.arbitration_id, data=m.data, extended_id=m.is_extended_id)

    def _tx(self, msg):
        self.bus.send(can.Message(arbitration_id=msg.arbitration_id, data=msg.data, is_extended_id=msg.is_extended_id))

    def open(self):
        self.opened = True
        return self

    def __enter__(self):
        return self

    def __exit__(self, *_):
        self.close()

    def is_open(self):
        return self.opened

    def close(self):
        self.opened = False

    def specific_send(self, payload, timeout=None):
        self.layer.send(payload)
        deadline = time.monotonic() + 5
        while self.layer.transmitting() and time.monotonic() < deadline:
            self.layer.process(rx_timeout=0.002)

    def specific_wait_frame(self, timeout=None):
        deadline = time.monotonic() + (timeout if timeout is not None else 1.0)
        while time.monotonic() < deadline:
            self.layer.process(rx_timeout=0.002)
            if self.layer.available():
                return bytes(self.layer.recv())
        raise TimeoutException(f"no ISO-TP message within {timeout} s")

    def empty_rxqueue(self):
        self.layer.stop_receiving()
        while self.layer.available():
            self.layer.recv()

    def empty_txqueue(self):
        self.layer.stop_sending()


def dev_key(ecu):
    with open("keys/dev.toml", "rb") as f:
        return bytes.fromhex(tomllib.load(f)[ecu]["security_access"])


def security_algo(ecu):
    """docs/diagnostics.md: key = AES-128-CMAC(ECU key, seed), computed here with
    pycryptodome, not with the project's code."""
    def algo(level, seed, params=None):
        mac = CMAC.new(dev_key(ecu), ciphermod=AES)
        mac.update(bytes(seed))
        return mac.digest()
    return algo


def client(bus, ecu):
    config = dict(udsoncan.configs.default_client_config)
    config.update({"data_identifiers": DIDS, "request_timeout": 5, "p2_timeout": 2, "p2_star_timeout": 6,
                   "dtc_snapshot_did_size": 2, "exception_on_unexpected_response": True,
                   "security_algo": security_algo(ecu)})
    return Client(Connection(bus, ecu), config=config)


def record(results, ecu, what, call):
    """Run `call`; one result: positive (with its value) or its NRC, or a timeout."""
    r = {"ecu": ecu, "what": what}
    try:
        v = call()
        r.update(ok=True, value=v)
    except NegativeResponseException as e:
        r.update(ok=False, nrc=e.response.code)
    except TimeoutException:
        r.update(ok=False, nrc=None, timeout=True)
    results.append(r)
    print(json.dumps(r, default=str), flush=True)
    return r


def services(bus, results):
    for ecu in ECUS:
        with client(bus, ecu) as c:
            ids = [0xF190, 0xF18C, 0xF187, 0xF195, 0xF186]
            record(results, ecu, "identification", lambda: {hex(k): v for k, v in c.read_data_by_identifier(ids).service_data.values.items()})
            record(results, ecu, "live", lambda: {hex(k): v for k, v in c.read_data_by_identifier(LIVE[ecu]).service_data.values.items()})
            record(results, ecu, "unknown DID", lambda: c.read_data_by_identifier([0x1234]).positive)
            record(results, ecu, "tester present", lambda: c.tester_present().positive)
            record(results, ecu, "programming session", lambda: c.change_session(DiagnosticSessionControl.Session.programmingSession).positive)
            record(results, ecu, "communication control in default session",
                   lambda: c.communication_control(CommunicationControl.ControlType.disableRxAndTx, 1).positive)
            record(results, ecu, "extended session", lambda: c.change_session(DiagnosticSessionControl.Session.extendedDiagnosticSession).positive)
            record(results, ecu, "session now", lambda: c.read_data_by_identifier_first(0xF186))
            record(results, ecu, "dtc setting off", lambda: c.control_dtc_setting(ControlDTCSetting.SettingType.off).positive)
            record(results, ecu, "dtc setting on", lambda: c.control_dtc_setting(ControlDTCSetting.SettingType.on).positive)
            record(results, ecu, "supported dtcs", lambda: [(d.id, d.status.get_byte_as_int()) for d in c.get_supported_dtc().service_data.dtcs])
            record(results, ecu, "dtc count", lambda: c.get_number_of_dtc_by_status_mask(0xFF).service_data.dtc_count)
            record(results, ecu, "default session", lambda: c.change_session(DiagnosticSessionControl.Session.defaultSession).positive)
    # The valve and pump test is refused while the car moves (0x22).
    with client(bus, "HCU") as c:
        c.change_session(DiagnosticSessionControl.Session.extendedDiagnosticSession)
        record(results, "HCU", "valve test moving", lambda: c.start_routine(0x0201).positive)
        c.change_session(DiagnosticSessionControl.Session.defaultSession)
    # The HCU restarts on a hard reset and answers again, in the default session.
    with client(bus, "HCU") as c:
        record(results, "HCU", "hard reset", lambda: c.ecu_reset(ECUReset.ResetType.hardReset).positive)
        time.sleep(0.5)
        record(results, "HCU", "session after reset", lambda: c.read_data_by_identifier_first(0xF186))
    # SecurityAccess, then a calibration write on the MCU: refused while locked, out of
    # range refused, in range written and read back.
    with client(bus, "MCU") as c:
        c.change_session(DiagnosticSessionControl.Session.extendedDiagnosticSession)
        record(results, "MCU", "write locked", lambda: c.write_data_by_identifier(0x0400, 100.0).positive)
        record(results, "MCU", "wrong key", lambda: c.send_key(1, bytes(16)).positive)
        record(results, "MCU", "unlock", lambda: c.unlock_security_access(1).positive)
        record(results, "MCU", "write out of range", lambda: c.write_data_by_identifier(0x0400, -5.0).positive)
        record(results, "MCU", "write", lambda: c.write_data_by_identifier(0x0400, 100.0).positive)
        record(results, "MCU", "read back", lambda: c.read_data_by_identifier_first(0x0400))
        c.change_session(DiagnosticSessionControl.Session.defaultSession)
    # The MCU silenced for a second (communication control), then back: the VCU sees it.
    with client(bus, "MCU") as c:
        c.change_session(DiagnosticSessionControl.Session.extendedDiagnosticSession)
        record(results, "MCU", "disable tx", lambda: c.communication_control(CommunicationControl.ControlType.enableRxAndDisableTx, 1).positive)
        time.sleep(1.0)
        record(results, "MCU", "enable tx", lambda: c.communication_control(CommunicationControl.ControlType.enableRxAndTx, 1).positive)
        c.change_session(DiagnosticSessionControl.Session.defaultSession)


def dtcs(bus, results):
    lost_mcu = 0xC11087  # U0110-87: lost communication with the drive motor control module
    with client(bus, "VCU") as c:
        record(results, "VCU", "dtcs by mask", lambda: [(d.id, d.status.get_byte_as_int()) for d in c.get_dtc_by_status_mask(0xFF).service_data.dtcs])
        # Record 0x02: the latest failure (the kill; 0x01 may be the start-up's).
        record(results, "VCU", "snapshot", lambda: [(s.record_number, hex(s.did), s.data)
                                                   for s in c.get_dtc_snapshot_by_dtc_number(lost_mcu, record_number=2).service_data.dtcs[0].snapshots])
        record(results, "VCU", "extended data", lambda: [(e.record_number, e.raw_data.hex()) for e in
                                                        c.get_dtc_extended_data_by_dtc_number(lost_mcu, record_number=0xFF, data_size=1).service_data.dtcs[0].extended_data])
        record(results, "VCU", "clear", lambda: c.clear_dtc(0xFFFFFF).positive)
        time.sleep(0.3)
        record(results, "VCU", "dtcs after clear", lambda: [(d.id, d.status.get_byte_as_int()) for d in c.get_dtc_by_status_mask(0xFF).service_data.dtcs])
        record(results, "VCU", "unknown group", lambda: c.clear_dtc(0x123456).positive)


def routine(bus, results):
    with client(bus, "HCU") as c:
        # Wait for the car to stand: the HCU's reference speed (0.01 km/h) below 0.5 km/h.
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and c.read_data_by_identifier_first(0x0203)[0] >= 50:
            time.sleep(0.5)
        record(results, "HCU", "standing", lambda: c.read_data_by_identifier_first(0x0203))
        c.change_session(DiagnosticSessionControl.Session.extendedDiagnosticSession)
        # The test aborts (0x10) when the wheel pressures stay lost for 0.1 s or cut one phase a
        # fifth time (a shorter loss reruns the phase it cut): stalls of User-Mode Linux's
        # one CPU can do that; a workshop runs it again.
        for attempt in (1, 2):
            r = record(results, "HCU", "valve test", lambda: c.start_routine(0x0201).service_data.routine_status_record.hex())
            r["attempt"] = attempt
            if r.get("nrc") != 0x10:
                break
        record(results, "HCU", "valve test result", lambda: c.get_routine_result(0x0201).service_data.routine_status_record.hex())


def main():
    phase, out = sys.argv[1], sys.argv[2]
    # Started ahead with --after FILE: imported and connected before the car's real-time
    # processes take the guest's CPU, it says so in FILE.ready and starts once FILE exists,
    # as a tester plugged in before the car starts (imports alone take seconds there).
    go = sys.argv[sys.argv.index("--after") + 1] if "--after" in sys.argv else None
    results = []
    with can.Bus(interface="socketcan", channel="vcan0") as bus:
        if go:
            # Only the ECUs' answers meanwhile: the car's traffic queued while it waits would
            # stand between the tester and its first flow control.
            bus.set_filters([{"can_id": rx + 8, "can_mask": 0x7FF, "extended": False} for rx in ECUS.values()])
            open(go + ".ready", "w").close()
            while not os.path.exists(go):
                time.sleep(0.01)
        {"services": services, "dtcs": dtcs, "routine": routine}[phase](bus, results)
    with open(out, "w") as f:
        json.dump(results, f, default=str, indent=1)


if __name__ == "__main__":
    main()
