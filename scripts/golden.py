#!/usr/bin/env python3
"""Golden vectors for the generated codec, made by cantools from the DBCs.

For every message of every DBC in dbc/: signals at their minimum, at their
maximum, at their start value, and 16 sets of seeded random values anywhere in
[min, max] (most of them off the LSB grid, so that rounding is tested).
cantools encodes each set (strict range checks) and decodes the bytes again.
The result, dbc/tests/golden.json, is what `cargo test -p dbc --test golden`
compares the Rust codec against, byte for byte.

    scripts/golden.py          write dbc/tests/golden.json
    scripts/golden.py --check  exit 1 if the file is not what cantools makes now
"""
import argparse
import json
import pathlib
import random
import sys

import cantools

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = ROOT / "dbc" / "tests" / "golden.json"
RANDOM_SETS = 16
SEED = 20181202  # fixed: the file must be reproducible


def value_sets(msg, rng):
    def pick(sig, mode):
        if sig.choices:
            keys = sorted(int(k) for k in sig.choices)
            return {"min": keys[0], "max": keys[-1]}.get(mode, rng.choice(keys))
        lo, hi = sig.minimum, sig.maximum
        if mode == "min":
            return lo
        if mode == "max":
            return hi
        if mode == "initial":
            raw = sig.raw_initial if sig.raw_initial is not None else 0
            return raw * sig.scale + sig.offset
        v = rng.uniform(lo, hi)
        # Every other set stays on a one-decimal grid, where truncating codecs go wrong.
        return round(v, 1) if rng.random() < 0.5 and lo <= round(v, 1) <= hi else v

    modes = ["min", "max", "initial"] + ["random"] * RANDOM_SETS
    for mode in modes:
        yield {s.name: pick(s, mode) for s in msg.signals}


def build():
    rng = random.Random(SEED)
    vectors = []
    for path in sorted((ROOT / "dbc").glob("*.dbc")):
        db = cantools.database.load_file(str(path), strict=True)
        for msg in db.messages:
            for values in value_sets(msg, rng):
                # Start values written without a choice entry are still valid raw numbers.
                data = msg.encode(values, scaling=True, strict=True)
                decoded = msg.decode(data, decode_choices=False, scaling=True)
                vectors.append({
                    "dbc": path.name,
                    "message": msg.name,
                    "values": values,
                    "data": data.hex().upper(),
                    "decoded": {k: float(v) for k, v in decoded.items()},
                })
    return {"generator": f"cantools {cantools.__version__}", "seed": SEED, "vectors": vectors}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="compare with the committed file instead of writing it")
    args = ap.parse_args()
    new = build()
    text = json.dumps(new, indent=1, sort_keys=True) + "\n"
    if args.check:
        old = OUT.read_text() if OUT.exists() else ""
        old_v = json.loads(old)["vectors"] if old else None
        if old_v != new["vectors"]:
            print(f"{OUT.relative_to(ROOT)} is out of date with the DBCs or cantools: run scripts/golden.py", file=sys.stderr)
            return 1
        print(f"golden vectors up to date ({len(new['vectors'])} vectors)")
        return 0
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(text)
    print(f"wrote {len(new['vectors'])} vectors to {OUT.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
