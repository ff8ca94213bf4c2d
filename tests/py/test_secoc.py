"""SecOC against an independent implementation: every authenticator and every SEC_Sync of
an in-process run's bus.log checked with pycryptodome's AES-CMAC, the keys read from
keys/dev.toml, the freshness rebuilt as docs/interface.md tells a receiver to."""
import hashlib
import tomllib

import can
import cantools
import pytest
from Crypto.Cipher import AES
from Crypto.Hash import CMAC

from conftest import ROOT, cargo_run


def cmac32(key, data):
    c = CMAC.new(key, ciphermod=AES)
    c.update(data)
    return int.from_bytes(c.digest()[:4], "big")


def attr(msg, name):
    a = msg.dbc.attributes.get(name) if msg.dbc else None
    return a.value if a is not None else None


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("secoc")
    cargo_run("--release", "--bin", "plant", "--", "run", str(ROOT / "scenarios" / "integrated.toml"),
              "--out", str(out / "run"), "--no-figures")
    dbs = {"vcan0": cantools.database.load_file(str(ROOT / "dbc" / "vehicle.dbc")),
           "vcan1": cantools.database.load_file(str(ROOT / "dbc" / "io.dbc"))}
    return list(can.CanutilsLogReader(str(out / "run" / "bus.log"))), dbs


def keys():
    return {n: bytes.fromhex(k) for n, k in tomllib.loads((ROOT / "keys" / "dev.toml").read_text())["secoc"].items()}


def test_the_development_keys_are_what_the_file_says_they_are():
    """Each is the first 16 bytes of SHA-256("ehb-emu development key <NAME>")."""
    for name, key in keys().items():
        assert key == hashlib.sha256(f"ehb-emu development key {name}".encode()).digest()[:16], name


def test_every_authenticator_and_sync_of_a_run_verifies(run):
    frames, dbs = run
    k = keys()
    sync = dbs["vcan0"].get_message_by_name("SEC_Sync")
    sync_id = attr(sync, "SecOcDataId")
    # Per channel: the authenticators, each with the IDs it covers.
    auths = {}
    for ch, db in dbs.items():
        for m in db.messages:
            if attr(m, "SecOcRole") == 1:
                covers = [attr(m, "SecOcAuthFor")] + ([attr(m, "SecOcAuthFor2")] if attr(m, "SecOcAuthFor2") else [])
                auths[(ch, m.frame_id)] = (m, covers)
    assert len(auths) == 6
    epoch = None
    latest_data = {}
    latest_fv = {}
    checked = {}
    syncs = 0
    for f in frames:
        ch, fid, data = f.channel, f.arbitration_id, bytes(f.data)
        if ch == "vcan0" and fid == sync.frame_id:
            v = sync.decode(data)
            e = int(v["Epoch"])
            assert v["Mac"] == cmac32(k["SEC_Sync"], sync_id.to_bytes(2, "big") + e.to_bytes(4, "big"))
            assert epoch is None or e == epoch + 1, "one more epoch at every sync"
            epoch, syncs = e, syncs + 1
            continue
        if (ch, fid) not in auths:
            latest_data[(ch, fid)] = data
            continue
        m, covers = auths[(ch, fid)]
        v = m.decode(data)
        payload = b"".join(latest_data[(ch, c)] for c in covers)
        data_id = attr(m, "SecOcDataId")
        ok = False
        # The sender's epoch is the receiver's or one either side; the counter's high bits
        # from the last accepted within that epoch.
        for e in (epoch, epoch + 1, epoch - 1):
            last = latest_fv.get(m.name)
            if last is not None and last[0] == e:
                c = (last[1] & ~0xFF) | int(v["FvCounter"])
                c += 0x100 if c <= last[1] else 0
            else:
                c = int(v["FvCounter"])
            if last is not None and (e, c) <= last:
                continue
            msg = data_id.to_bytes(2, "big") + payload + e.to_bytes(4, "big") + c.to_bytes(2, "big")
            if cmac32(k[m.name], msg) == v["Mac"]:
                latest_fv[m.name] = (e, c)
                ok = True
                break
        assert ok, f"{m.name} at {f.timestamp}: no freshness value newer than {latest_fv.get(m.name)} proves it"
        checked[m.name] = checked.get(m.name, 0) + 1
    # The run's length in its frames' times (the integrated scenario: about 7 s): every
    # authenticator verified at every one of its periods (the slowest 20 ms, the valve
    # drives' 5 ms), a sync every 100 ms; 2 % of each spared for the run's first and last.
    run_s = frames[-1].timestamp - frames[0].timestamp
    assert run_s > 6.0, run_s
    assert syncs >= 0.98 * run_s / 0.1, (syncs, run_s)
    assert set(checked) == {m.name for m, _ in auths.values()}
    assert checked["HCU_ValveDriveAuth"] >= 0.98 * run_s / 0.005, (checked, run_s)
    assert min(checked.values()) >= 0.98 * run_s / 0.02, (checked, run_s)
