#!/usr/bin/env bash
# Run a vcan test script natively where the host has vcan, else in the QEMU guest.
#
#   scripts/vcan-run.sh TEST_SCRIPT OUT_DIR [IN_DIR]
#
# The script runs as `sh test.sh` in a folder laid out as in the guest
# (bin/ release binaries, scripts/, dbc/, in/ a copy of IN_DIR, out/);
# OUT_DIR receives out/.
# EHB_VCAN=guest forces the guest, EHB_VCAN=native forbids it.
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
if [ "$mode" != guest ] && native_ok; then
  echo "vcan-run: this kernel has vcan: running $(basename "$TEST") natively" >&2
  WORK=$(mktemp -d "${TMPDIR:-/tmp}/ehb-vcan.XXXXXX")
  trap 'rm -rf "$WORK"' EXIT
  mkdir -p "$WORK"/{bin,out}
  for b in "$ROOT"/target/release/{vcu,hcu,mcu,plant,conformance}; do [ -x "$b" ] && cp "$b" "$WORK/bin/"; done
  cp -r "$ROOT/scripts" "$ROOT/dbc" "$ROOT/scenarios" "$WORK/"
  cp "$TEST" "$WORK/test.sh"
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
exec "$ROOT/scripts/guest-test.sh" "$TEST" "$OUT" ${IN:+"$IN"}
