#!/usr/bin/env bash
# Run a vcan test script natively where the host has vcan, else in User-Mode Linux.
#
#   scripts/vcan-run.sh TEST_SCRIPT OUT_DIR [IN_DIR]
#
# The script runs as `sh test.sh` in a folder laid out as in the guest
# (bin/ release binaries, scripts/, dbc/, in/ a copy of IN_DIR, out/);
# OUT_DIR receives out/.
# EHB_VCAN=uml forces User-Mode Linux (scripts/uml.sh), EHB_VCAN=native forbids it.
# Exit status: the test script's; 77 (one line why) when neither native vcan nor
# User-Mode Linux can be had here, so that a test runner can skip.
set -euo pipefail
die() { echo "vcan-run: $*" >&2; exit 1; }
[ $# -eq 2 ] || [ $# -eq 3 ] || die "usage: scripts/vcan-run.sh TEST_SCRIPT OUT_DIR [IN_DIR]"
ROOT=$(cd "$(dirname "$0")/.." && pwd)
TEST=$(realpath "$1")
OUT=$2
IN=${3:-}

native_ok() {
  [ "$(id -u)" -eq 0 ] || return 1
  modprobe vcan 2>/dev/null || true
  ip link add dev ehbprobe0 type vcan 2>/dev/null || return 1
  ip link del dev ehbprobe0 2>/dev/null || true
  return 0
}

mode=${EHB_VCAN:-auto}
if [ "$mode" != uml ] && native_ok; then
  echo "vcan-run: this kernel has vcan: running $(basename "$TEST") natively" >&2
  WORK=$(mktemp -d "${TMPDIR:-/tmp}/ehb-vcan.XXXXXX")
  trap 'rm -rf "$WORK"' EXIT
  mkdir -p "$WORK"/{bin,out}
  for b in "$ROOT"/target/release/{vcu,hcu,mcu,plant,conformance,verdict,canlog,diag}; do [ -x "$b" ] && cp "$b" "$WORK/bin/"; done
  cp -r "$ROOT/scripts" "$ROOT/dbc" "$ROOT/scenarios" "$ROOT/keys" "$WORK/"
  cp "$TEST" "$WORK/test.sh"
  # Helpers the test scripts share, when beside them.
  for f in lib.sh spoof.py uds_client.py; do
    [ ! -f "$(dirname "$TEST")/$f" ] || cp "$(dirname "$TEST")/$f" "$WORK/$f"
  done
  # The ECU written from docs/interface.md alone (tests/py/test_vcan.py runs it).
  cp "$ROOT/tests/py/third_party_mcu.py" "$WORK/"
  [ -z "$IN" ] || cp -r "$IN" "$WORK/in"
  mkdir -p "$OUT"
  set +e
  (cd "$WORK" && sh ./test.sh > out/test.log 2>&1)
  rc=$?
  set -e
  cp -r "$WORK/out/." "$OUT/"
  [ $rc -eq 0 ] || { echo "vcan-run: $(basename "$TEST") failed with status $rc:" >&2; cat "$OUT/test.log" >&2; }
  exit $rc
fi
[ "$mode" = native ] && die "EHB_VCAN=native, but this kernel cannot create vcan interfaces (or we are not root)"
if ! why=$("$ROOT/scripts/uml.sh" --check); then
  echo "vcan-run: skipped: this kernel has no vcan (or we are not root), and User-Mode Linux cannot run here: $why" >&2
  exit 77
fi
echo "vcan-run: this kernel has no vcan: running $(basename "$TEST") in User-Mode Linux" >&2
set +e
EHB_VCAN=native "$ROOT/scripts/uml.sh" "$ROOT/scripts/vcan-run.sh" "$TEST" "$OUT" ${IN:+"$IN"}
rc=$?
set -e
[ $rc -ne 125 ] || { echo "vcan-run: skipped: User-Mode Linux could not run (see above)" >&2; exit 77; }
exit $rc
