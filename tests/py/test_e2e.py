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


@pytest.mark.parametrize("length,undetected", [(4, 18), (6, 87), (8, 198)])
def test_crc8_undetected_3_bit_errors(length, undetected):
    """The reference counts of tests/tests/hostile.rs, from autosar-e2e's own check.

    Every 1- and 2-bit error fails the Profile 11 CRC; of the 3-bit errors, the
    given number pass (CRC-8 poly 0x1D has Hamming distance 3 at 4-8 bytes).
    The CRC is linear, so one payload stands for all.
    """
    from itertools import combinations

    data_id = 0x123
    good = bytearray(bytes(range(0x31, 0x31 + length)))
    # Counter 0: no 3 flips reach 15, which autosar-e2e's check refuses before its CRC.
    good[1] = good[1] & 0xF0
    p11.e2e_p11_protect(good, data_id, length=length, increment_counter=False)
    assert p11.e2e_p11_check(bytearray(good), data_id, length=length)
    passed = {1: 0, 2: 0, 3: 0}
    for k in (1, 2, 3):
        for bits in combinations(range(8 * length), k):
            bad = bytearray(good)
            for b in bits:
                bad[b // 8] ^= 1 << (b % 8)
            passed[k] += p11.e2e_p11_check(bad, data_id, length=length)
    assert passed[1] == 0 and passed[2] == 0
    assert passed[3] == undetected
