"""An MCU written from docs/interface.md alone: python-can for the buses, cantools for
the DBCs, no code of this project. tests/py/test_vcan.py runs the car with it in place of
the emulated MCU (scripts/run.sh --without mcu) in User-Mode Linux.

    python3 third_party_mcu.py DBC_DIR [--vehicle vcan0] [--io vcan1] [--keys KEYFILE]

Stops on SIGINT or SIGTERM. What it does, as the document says:
- reads VCU_MotorCmd, BCU_Status, SNS_Speed (vehicle) and INV_Status, INV_Speed (I/O),
  each valid after two consecutive accepted frames and timed out after three cycle
  times without one (also from start-up); a frame is accepted when its length, its E2E
  CRC and its counter (last + 1 .. + the message's maximum jump, modulo 15; any after
  start-up or a timeout) and its values are right;
- available regenerative torque per motor: min(peak torque, peak power / |omega|),
  times the fade k(v) = clamp((v - 5) / (20 - 5), 0, 1), zero when the battery does not
  allow charging, both scaled down when (Tf |wf| + Tr |wr|) * 0.87 exceeds the charge
  power limit; peaks 130 and 135 N m, 28 and 27 kW;
- the inverter command: the VCU's targets clamped to [-available, peak] while
  RegenEnable is Enabled, zero when Disabled, ramped to zero at 500 N m/s when the
  command is lost, zero and disabled (the safe state) without valid inverter feedback;
- sends every message at its DBC period from start-up, E2E-protected: CRC-8, polynomial
  0x1D, start 0x00, no final XOR, over the data ID (low, high) and bytes 1..DLC-1;
- SecOC: takes the epoch from SEC_Sync (its MAC right, newer than the one it has); takes
  VCU_MotorCmd only with the VCU_MotorCmdAuth that follows it (the freshness value newer
  than the last accepted, the MAC right); sends MCU_InverterCmd, once it has an epoch,
  followed by MCU_InverterCmdAuth: the counter's low byte and the first 4 bytes of
  AES-128-CMAC over SecOcDataId, the payload, the epoch and the counter (pycryptodome),
  with the keys of the key file (default: keys/dev.toml beside DBC_DIR).
"""
import math
import select
import signal
import sys
import time
from pathlib import Path

import tomllib

import can
import cantools
from Crypto.Cipher import AES
from Crypto.Hash import CMAC

PEAK_NM = (130.0, 135.0)
PEAK_W = (28000.0, 27000.0)
FADE_END_KMH, FADE_START_KMH = 5.0, 20.0
EFFICIENCY = 0.87
LOSS_RAMP_NM_PER_S = 500.0
VALID_AFTER = 2
TIMEOUT_PERIODS = 3
COUNTER_MAX = 14


def crc8_p11(data_id, payload):
    crc = 0x00
    for b in [data_id & 0xFF, data_id >> 8, *payload[1:]]:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def attr(db, msg, name, default):
    """A message's DBC attribute (as cantools keeps it), or the default."""
    a = msg.dbc.attributes.get(name) if msg.dbc else None
    if a is None:
        d = db.dbc.attribute_definitions.get(name)
        return d.default_value if d is not None else default
    return a.value


class Input:
    """One received message: its E2E check, validity and timeout."""

    def __init__(self, db, name, now):
        self.msg = db.get_message_by_name(name)
        self.data_id = attr(db, self.msg, "E2E_DataID", 0)
        self.max_delta = attr(db, self.msg, "E2E_MaxDeltaCounter", 2)
        self.timeout = self.msg.cycle_time / 1000.0 * TIMEOUT_PERIODS
        self.last_counter = None
        self.streak = 0
        self.last_ok = now
        self.value = None

    def offer(self, frame, now):
        data = bytes(frame.data)
        if len(data) != self.msg.length or crc8_p11(self.data_id, data) != data[0]:
            return
        c = data[1] & 0x0F
        if c > COUNTER_MAX:
            return
        if self.last_counter is not None:
            delta = (c - self.last_counter) % (COUNTER_MAX + 1)
            if delta == 0 or delta > self.max_delta:
                self.last_counter = c
                return
        self.last_counter = c
        try:
            value = self.msg.decode(data, decode_choices=False)
        except Exception:
            return
        for s in self.msg.signals:
            v = value[s.name]
            if (s.minimum is not None and v < s.minimum - 1e-9) or (s.maximum is not None and v > s.maximum + 1e-9):
                return
        self.value = value
        self.streak += 1
        self.last_ok = now

    def get(self, now):
        if now - self.last_ok > self.timeout:
            self.streak = 0
            self.last_counter = None
            self.value = None
        return self.value if self.streak >= VALID_AFTER else None


class Output:
    def __init__(self, db, bus, name, auth=None):
        self.msg = db.get_message_by_name(name)
        self.auth = auth
        self.bus = bus
        self.data_id = attr(db, self.msg, "E2E_DataID", 0)
        # E2E_Profile is an enumeration: cantools gives its index (1 = P11) or its name.
        self.protected = attr(db, self.msg, "E2E_Profile", 0) in (1, "P11")
        self.period = self.msg.cycle_time / 1000.0
        self.counter = 0

    def send(self, values):
        full = {s.name: 0 for s in self.msg.signals}
        full.update(values)
        for s in self.msg.signals:
            if s.minimum is not None and s.maximum is not None and s.choices is None:
                full[s.name] = min(max(full[s.name], s.minimum), s.maximum)
        data = bytearray(self.msg.encode(full, strict=False))
        if self.auth is not None and self.auth.sec.epoch is None:
            return  # no epoch yet: an authenticated message is not sent
        if self.protected:
            data[1] = (data[1] & 0xF0) | self.counter
            data[0] = crc8_p11(self.data_id, data)
            self.counter = 0 if self.counter >= COUNTER_MAX else self.counter + 1
        try:
            self.bus.send(can.Message(arbitration_id=self.msg.frame_id, data=bytes(data), is_extended_id=False))
        except can.CanError:
            pass
        if self.auth is not None:
            self.auth.send(bytes(data))


def available(omega, v_kmh, charge_limit_w):
    lims = []
    for peak_nm, peak_w, w in zip(PEAK_NM, PEAK_W, omega):
        lims.append(min(peak_nm, peak_w / abs(w)) if abs(w) > 1e-3 else peak_nm)
    k = min(max((v_kmh - FADE_END_KMH) / (FADE_START_KMH - FADE_END_KMH), 0.0), 1.0)
    f, r = lims[0] * k, lims[1] * k
    reason = "LowSpeed" if k < 1.0 else ("MotorPower" if any(
        abs(w) > 1e-3 and p_w / abs(w) < p_nm for p_nm, p_w, w in zip(PEAK_NM, PEAK_W, omega)) else "MotorTorque")
    if charge_limit_w is None:
        return 0.0, 0.0, "Battery"
    power = (f * abs(omega[0]) + r * abs(omega[1])) * EFFICIENCY
    if power > max(charge_limit_w, 0.0):
        s = max(charge_limit_w, 0.0) / power if power > 0 else 0.0
        f, r, reason = f * s, r * s, "Battery"
    return f, r, reason


def cmac32(key, data):
    c = CMAC.new(key, ciphermod=AES)
    c.update(data)
    return int.from_bytes(c.digest()[:4], "big")


class SecOC:
    """The freshness epoch from SEC_Sync, and the MACs of the authenticators."""

    def __init__(self, vdb, keys):
        self.sync = vdb.get_message_by_name("SEC_Sync")
        self.sync_key = bytes.fromhex(keys["SEC_Sync"])
        self.sync_id = attr(vdb, self.sync, "SecOcDataId", 0)
        self.keys = {n: bytes.fromhex(k) for n, k in keys.items()}
        self.epoch = None

    def take_sync(self, data):
        if len(data) != self.sync.length:
            return
        v = self.sync.decode(data)
        ok = v["Mac"] == cmac32(self.sync_key, self.sync_id.to_bytes(2, "big") + int(v["Epoch"]).to_bytes(4, "big"))
        if ok and (self.epoch is None or v["Epoch"] > self.epoch):
            self.epoch = int(v["Epoch"])

    def mac(self, auth, data_id, payload, epoch, counter):
        return cmac32(self.keys[auth], data_id.to_bytes(2, "big") + payload
                      + epoch.to_bytes(4, "big") + counter.to_bytes(2, "big"))


class AuthIn:
    """A received message behind its authenticator: the data frames held (the latest two)
    until the authenticator comes, handed to `target` only when it proves one of them."""

    def __init__(self, db, sec, name, target):
        self.auth = db.get_message_by_name(name + "Auth")
        self.data_id = attr(db, self.auth, "SecOcDataId", 0)
        self.sec, self.target = sec, target
        self.pending = []
        self.latest = None  # (epoch, counter)

    def data(self, frame):
        self.pending = [frame] + self.pending[:1]

    def authenticator(self, frame, now):
        pending, self.pending = self.pending, []
        d = bytes(frame.data)
        if self.sec.epoch is None or len(d) != self.auth.length or not pending:
            return
        v = self.auth.decode(d)
        low, tag = int(v["FvCounter"]), int(v["Mac"])
        e = self.sec.epoch
        for epoch in (e, e + 1, e - 1):
            if self.latest is not None and self.latest[0] == epoch:
                c = (self.latest[1] & ~0xFF) | low
                if c <= self.latest[1]:
                    c += 0x100
            else:
                c = low
            if self.latest is not None and (epoch, c) <= self.latest:
                continue
            for f in pending:
                if self.sec.mac(self.auth.name, self.data_id, bytes(f.data), epoch, c) == tag:
                    self.latest = (epoch, c)
                    self.target.offer(f, now)
                    return


class AuthOut:
    """An authenticator this unit sends after the frame it covers."""

    def __init__(self, db, bus, sec, name):
        self.auth = db.get_message_by_name(name + "Auth")
        self.data_id = attr(db, self.auth, "SecOcDataId", 0)
        self.bus, self.sec = bus, sec
        self.epoch, self.counter = None, 0

    def send(self, payload):
        if self.epoch != self.sec.epoch:
            self.epoch, self.counter = self.sec.epoch, 0
        tag = self.sec.mac(self.auth.name, self.data_id, payload, self.epoch, self.counter)
        data = self.auth.encode({"FvCounter": self.counter & 0xFF, "Mac": tag})
        self.counter += 1
        try:
            self.bus.send(can.Message(arbitration_id=self.auth.frame_id, data=data, is_extended_id=False))
        except can.CanError:
            pass


def choice(msg, sig, name):
    for raw, n in msg.get_signal_by_name(sig).choices.items():
        if str(n) == name:
            return raw
    raise KeyError(f"{msg.name}.{sig} has no value {name}")


def main():
    args = sys.argv[1:]
    dbc_dir = Path(args[0])
    vehicle_if = args[args.index("--vehicle") + 1] if "--vehicle" in args else "vcan0"
    io_if = args[args.index("--io") + 1] if "--io" in args else "vcan1"
    key_file = Path(args[args.index("--keys") + 1]) if "--keys" in args else dbc_dir.parent / "keys" / "dev.toml"
    vdb = cantools.database.load_file(str(dbc_dir / "vehicle.dbc"))
    iodb = cantools.database.load_file(str(dbc_dir / "io.dbc"))
    sec = SecOC(vdb, tomllib.loads(key_file.read_text())["secoc"])
    reads_v = ["VCU_MotorCmd", "BCU_Status", "SNS_Speed"]
    reads_io = ["INV_Status", "INV_Speed"]
    filt = lambda db, names: [{"can_id": db.get_message_by_name(n).frame_id, "can_mask": 0x7FF} for n in names]
    vbus = can.Bus(interface="socketcan", channel=vehicle_if,
                   can_filters=filt(vdb, reads_v + ["VCU_MotorCmdAuth", "SEC_Sync"]))
    iobus = can.Bus(interface="socketcan", channel=io_if, can_filters=filt(iodb, reads_io))
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    t0 = time.monotonic()
    inputs = {n: Input(vdb, n, t0) for n in reads_v}
    inputs.update({n: Input(iodb, n, t0) for n in reads_io})
    by_id = {(0, inputs[n].msg.frame_id): inputs[n] for n in reads_v}
    by_id.update({(1, inputs[n].msg.frame_id): inputs[n] for n in reads_io})
    # VCU_MotorCmd only behind its authenticator.
    motor_cmd = AuthIn(vdb, sec, "VCU_MotorCmd", inputs["VCU_MotorCmd"])
    sync_id = (0, sec.sync.frame_id)
    auth_id = (0, motor_cmd.auth.frame_id)
    cmd_id = (0, inputs["VCU_MotorCmd"].msg.frame_id)
    out = {
        "MCU_InverterCmd": Output(iodb, iobus, "MCU_InverterCmd", AuthOut(iodb, iobus, sec, "MCU_InverterCmd")),
        "MCU_Status": Output(vdb, vbus, "MCU_Status"),
        "MCU_RegenAvail": Output(vdb, vbus, "MCU_RegenAvail"),
        "MCU_MotorSpeed": Output(vdb, vbus, "MCU_MotorSpeed"),
    }
    cmd_msg = vdb.get_message_by_name("VCU_MotorCmd")
    regen_enabled = choice(cmd_msg, "RegenEnable", "Enabled")
    charge_allowed = choice(vdb.get_message_by_name("BCU_Status"), "ChargeAllowed", "Allowed")
    inv_cmd = iodb.get_message_by_name("MCU_InverterCmd")
    status = vdb.get_message_by_name("MCU_Status")
    regen = vdb.get_message_by_name("MCU_RegenAvail")
    command = [0.0, 0.0]
    last = t0
    cycle = out["MCU_InverterCmd"].period
    slow = out["MCU_MotorSpeed"].period
    next_cycle, next_slow = t0, t0
    while not stop:
        for k, bus in enumerate((vbus, iobus)):
            while True:
                f = bus.recv(timeout=0)
                if f is None:
                    break
                if f.is_extended_id or f.is_remote_frame:
                    continue
                key = (k, f.arbitration_id)
                if key == sync_id:
                    sec.take_sync(bytes(f.data))
                elif key == cmd_id:
                    motor_cmd.data(f)
                elif key == auth_id:
                    motor_cmd.authenticator(f, time.monotonic())
                elif (i := by_id.get(key)) is not None:
                    i.offer(f, time.monotonic())
        now = time.monotonic()
        # The three 10 ms messages go out together, on one schedule (start + k * 10 ms).
        if now >= next_cycle:
            while next_cycle <= now:
                next_cycle += cycle
            dt, last = now - last, now
            inv, speed = inputs["INV_Status"].get(now), inputs["INV_Speed"].get(now)
            cmd = inputs["VCU_MotorCmd"].get(now)
            avail = None
            if inv is None or speed is None:
                command = [0.0, 0.0]
                enable = "Disabled"
            else:
                rpm = math.pi / 30.0
                omega = (speed["FrontMotorSpeed"] * rpm, speed["RearMotorSpeed"] * rpm)
                sns = inputs["SNS_Speed"].get(now)
                v = sns["VehicleSpeed"] if sns else 0.0
                b = inputs["BCU_Status"].get(now)
                charge = b["ChargePowerLimit"] * 1000.0 if b and b["ChargeAllowed"] == charge_allowed else None
                avail = available(omega, v, charge)
                if cmd is None:
                    step = LOSS_RAMP_NM_PER_S * dt
                    command = [c - min(max(c, -step), step) for c in command]
                elif cmd["RegenEnable"] == regen_enabled:
                    command = [min(max(cmd["FrontMotorTrqTgt"], -avail[0]), PEAK_NM[0]),
                               min(max(cmd["RearMotorTrqTgt"], -avail[1]), PEAK_NM[1])]
                else:
                    command = [0.0, 0.0]
                enable = "Enabled" if command != [0.0, 0.0] or cmd is not None else "Disabled"
            out["MCU_InverterCmd"].send({
                "InverterEnable": choice(inv_cmd, "InverterEnable", enable),
                "FrontTrqCmd": command[0], "RearTrqCmd": command[1]})
            if inv is not None:
                limited = cmd is not None and (abs(cmd["FrontMotorTrqTgt"] - command[0]) > 0.5
                                               or abs(cmd["RearMotorTrqTgt"] - command[1]) > 0.5)
                state = "Fault" if avail is None else ("Derated" if limited else "Ready")
                out["MCU_Status"].send({
                    "McuState": choice(status, "McuState", state),
                    "VcuCmdValid": choice(status, "VcuCmdValid", "Valid" if cmd is not None else "Invalid"),
                    "FrontMotorTrqAct": inv["FrontTrqAct"], "RearMotorTrqAct": inv["RearTrqAct"]})
            if avail is None:
                vals = {"RegenLimitReason": choice(regen, "RegenLimitReason", "Fault"),
                        "FrontRegenTrqMax": 0.0, "RearRegenTrqMax": 0.0}
            else:
                vals = {"RegenLimitReason": choice(regen, "RegenLimitReason", avail[2]),
                        "FrontRegenTrqMax": avail[0], "RearRegenTrqMax": avail[1]}
            out["MCU_RegenAvail"].send(vals)
        if now >= next_slow:
            while next_slow <= now:
                next_slow += slow
            speed = inputs["INV_Speed"].get(now)
            if speed is not None:
                out["MCU_MotorSpeed"].send({"FrontMotorSpeed": round(speed["FrontMotorSpeed"]),
                                            "RearMotorSpeed": round(speed["RearMotorSpeed"])})
        wake = min(next_cycle, next_slow)
        select.select([vbus, iobus], [], [], max(0.0, wake - time.monotonic()))
    vbus.shutdown()
    iobus.shutdown()


if __name__ == "__main__":
    main()
