"""E2E Profile 11 of the Rust codec against the PyPI autosar-e2e package.

autosar-e2e is an independent implementation (C, from the AUTOSAR spec) of
protect and of the CRC check. Its check returns only pass/fail, so the
counter classification is cross-checked against `p11_classify` below, a
separate reading of the Profile 11 check written from the specification.
"""
import json

import pytest
from e2e import crc, p11

from conftest import cargo_run


@pytest.fixture(scope="module")
def vectors():
    return json.loads(cargo_run("-p", "dbc", "--example", "e2e_vectors"))


def test_crc8_check_value():
    assert crc.calculate_crc8(b"123456789") == 0x4B


def test_protect_is_byte_identical(vectors):
    n = 0
    for m in vectors:
        prev = 14  # autosar-e2e increments the counter it finds: 14 -> 0 for the first frame
        for hexdata in m["frames"]:
            ours = bytes.fromhex(hexdata)
            theirs = bytearray(ours)
            theirs[0] = 0
            theirs[1] = (theirs[1] & 0xF0) | prev
            p11.e2e_p11_protect(theirs, m["data_id"], length=len(ours), increment_counter=True)
            assert bytes(theirs) == ours, m["message"]
            assert p11.e2e_p11_check(bytearray(ours), m["data_id"], length=len(ours))
            prev = ours[1] & 0x0F
            n += 1
    assert n >= 40 * 20


def p11_classify(state, data, data_id, max_delta):
    """AUTOSAR E2E Profile 11 check (plus the Initial status of the first good frame)."""
    if not p11.e2e_p11_check(bytearray(data), data_id, length=len(data)):
        return "WrongCrc"
    counter = data[1] & 0x0F
    if counter > 14:
        return "WrongSequence"
    last = state.get("last")
    state["last"] = counter
    if last is None:
        return "Initial"
    delta = (counter - last) % 15
    if delta == 0:
        return "Repeated"
    if delta == 1:
        return "Ok"
    if delta <= max_delta:
        return "OkSomeLost"
    return "WrongSequence"


def test_classification_matches(vectors):
    seen = set()
    for m in vectors:
        state = {}
        for f in m["stream"]:
            data = bytes.fromhex(f["data"])
            want = p11_classify(state, data, m["data_id"], m["max_delta_counter"])
            assert f["status"] == want, (m["message"], f)
            seen.add(want)
    # The stream exercised every status.
    assert seen == {"Initial", "Ok", "OkSomeLost", "Repeated", "WrongSequence", "WrongCrc"}
