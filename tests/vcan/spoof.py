"""A spoofer on vcan0 that knows the E2E protection but no key: for each VCU_BrakeCmd it
sees, it sends one with the next counter and a right CRC (AUTOSAR E2E Profile 11 as
docs/real-time.md gives it) demanding full braking, for DURATION seconds, starting DELAY
seconds after the first VCU_BrakeCmd it sees.

    python3 spoof.py DELAY DURATION
"""
import sys
import time

import can

ID = 0x80  # VCU_BrakeCmd (dbc/vehicle.dbc)
DATA_ID = None


def crc8(crc, data):
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def protect(payload, counter, data_id):
    payload[1] = (payload[1] & 0xF0) | (counter % 15)
    payload[0] = crc8(crc8(0x00, data_id.to_bytes(2, "little")), payload[1:])
    return payload


def main():
    import cantools
    db = cantools.database.load_file("dbc/vehicle.dbc")
    m = db.get_message_by_frame_id(ID)
    data_id = int(m.dbc.attributes["E2E_DataID"].value)
    bus = can.interface.Bus(channel="vcan0", interface="socketcan", receive_own_messages=False)
    bus.set_filters([{"can_id": ID, "can_mask": 0x7FF}])
    print("ready", flush=True)
    while bus.recv(1.0) is None:
        pass
    time.sleep(float(sys.argv[1]))
    until = time.monotonic() + float(sys.argv[2])
    sent = 0
    while time.monotonic() < until:
        f = bus.recv(0.1)
        if f is None:
            continue
        payload = bytearray(f.data)
        full = m.decode(bytes(payload), decode_choices=False)
        full.update(BrakeStrengthReq=1.0, FrontHydForceTgt=9000.0, RearHydForceTgt=6000.0)
        payload = bytearray(m.encode(full, strict=False))
        protect(payload, (payload[1] & 0x0F) + 1, data_id)
        bus.send(can.Message(arbitration_id=ID, data=bytes(payload), is_extended_id=False))
        sent += 1
    print(f"spoofed {sent} frames")
    bus.shutdown()


main()
