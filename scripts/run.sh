#!/usr/bin/env bash
# Run a scenario with the plant and every ECU as separate processes on vcan.
#
#   scripts/run.sh SCENARIO [--out DIR] [--clock realtime|lockstep] [--without NODE]... [--bin DIR]
#                  [--rt|--no-rt] [--allow-degraded]
#
# Brings up vcan0/vcan1 (scripts/vcan-up.sh), records both buses to DIR/bus.log
# (candump -L), starts `plant --scenario` and the ECUs (vcu, hcu, mcu; leave one
# out with --without to put a real unit in its place), waits for the plant to
# finish the scenario, then stops everything, runs the conformance report
# (DIR/conformance.txt) and prints the results table. The plant starts the
# scenario clock once it has heard every ECU it expects, so start order does
# not matter. No process is left behind: on Ctrl-C, on a crash of any node,
# on any error.
#
# --clock realtime (default): every node on the monotonic clock, as a real ECU runs.
# --clock lockstep: the plant is the time master (SIM_Sync per 5 ms tick); the
#   summary is the in-process run's (`plant run`), bit for bit, as fast as the
#   machine allows; the ECUs stop by themselves when the plant ends the run.
# A scenario with [[fault]] entries: each ECU applies its own (--faults FILE); a
#   scripted crash kills that process with SIGKILL and the run goes on without it.
# --bin DIR: where the release binaries are (default $CARGO_TARGET_DIR/release or
#   target/release, built if missing, after the vcan interfaces are checked).
# --rt: every node on SCHED_FIFO (--rt-priority 50; the plant 51), memory locked: the
#   default in real time where this user may (root, CAP_SYS_NICE or `ulimit -r`);
#   --no-rt: the ordinary scheduler.
# After the results, a table per node: inputs timed out, fall-backs to a degraded mode,
# cyclic-task overruns. A run in which any node timed an input out or fell back is not a
# clean result: run.sh then exits 1, unless --allow-degraded (or the scenario scripts
# faults, which are meant to degrade it).
# Exit codes: 0 done (and clean), 1 a node failed, the run failed or was not clean,
# 2 bad usage.
set -uo pipefail

die() { echo "run.sh: $1" >&2; exit "${2:-1}"; }
usage() { sed -n '2,30p' "$0" | sed 's/^# \{0,1\}//'; }

ROOT=$(cd "$(dirname "$0")/.." && pwd)
SCENARIO=""
OUT=""
CLOCK=realtime
BIN=""
RT=auto
ALLOW_DEGRADED=0
WITHOUT=()
while [ $# -gt 0 ]; do
  case $1 in
    -h|--help) usage; exit 0 ;;
    --out) OUT=${2:-}; shift 2 || die "--out needs a folder" 2 ;;
    --clock) CLOCK=${2:-}; shift 2 || die "--clock needs realtime or lockstep" 2 ;;
    --without) WITHOUT+=("$(echo "${2:-}" | tr 'A-Z' 'a-z')"); shift 2 || die "--without needs a node" 2 ;;
    --bin) BIN=${2:-}; shift 2 || die "--bin needs a folder" 2 ;;
    --rt) RT=1; shift ;;
    --no-rt) RT=0; shift ;;
    --allow-degraded) ALLOW_DEGRADED=1; shift ;;
    -*) die "unknown option $1 (see --help)" 2 ;;
    *) [ -z "$SCENARIO" ] || die "give one scenario (see --help)" 2; SCENARIO=$1; shift ;;
  esac
done
[ -n "$SCENARIO" ] || { usage >&2; exit 2; }
[ -f "$SCENARIO" ] || die "no scenario file $SCENARIO" 2
case $CLOCK in
  realtime|lockstep) ;;
  *) die "--clock is realtime or lockstep, not $CLOCK" 2 ;;
esac
ECUS=()
for n in vcu hcu mcu; do
  skip=0
  for w in "${WITHOUT[@]:-}"; do [ "$w" = "$n" ] && skip=1; done
  [ $skip -eq 1 ] || ECUS+=("$n")
done
for w in "${WITHOUT[@]:-}"; do
  case $w in vcu|hcu|mcu|"") ;; *) die "--without takes vcu, hcu or mcu, not $w" 2 ;; esac
done

# What can fail without a build or a folder first: the tools, then the interfaces.
command -v candump >/dev/null || die "candump is missing: install can-utils"
sh "$ROOT/scripts/vcan-up.sh" || die "the vcan interfaces are not up (see above)"
if [ -z "$BIN" ]; then
  BIN=${CARGO_TARGET_DIR:-$ROOT/target}/release
  if [ ! -x "$BIN/plant" ] || [ ! -x "$BIN/vcu" ] || [ ! -x "$BIN/conformance" ]; then
    (cd "$ROOT" && cargo build --release -q -p vcu -p hcu -p mcu -p rig -p runtime) || die "cargo build failed"
  fi
fi
for b in plant conformance "${ECUS[@]}"; do [ -x "$BIN/$b" ] || die "no binary $BIN/$b"; done
NAME=$(sed -n 's/^name *= *"\(.*\)".*/\1/p' "$SCENARIO" | head -1)
[ -n "$OUT" ] || OUT=runs/${NAME:-run}-$(date +%s)
mkdir -p "$OUT" || die "cannot create $OUT"

PIDS=()
cleanup() {
  for p in "${PIDS[@]:-}"; do [ -n "$p" ] && kill -INT "$p" 2>/dev/null; done
  sleep 0.3
  for p in "${PIDS[@]:-}"; do [ -n "$p" ] && kill -KILL "$p" 2>/dev/null; done
  wait 2>/dev/null
}
trap 'cleanup; exit 130' INT TERM
trap cleanup EXIT

# A large receive buffer (-r, 32 MiB; root may exceed rmem_max): a lockstep run is as
# fast as the machine, and candump, writing a file, must not drop what it cannot keep up with.
candump -r 33554432 -L vcan0 vcan1 > "$OUT/bus.log" 2> "$OUT/candump.stderr" &
CANDUMP=$!
PIDS+=($CANDUMP)
# Let candump write out its backlog: wait until bus.log stops growing (at most 20 s).
drain_log() {
  prev=-1
  for _ in $(seq 1 100); do
    cur=$(wc -c < "$OUT/bus.log")
    [ "$cur" = "$prev" ] && return
    prev=$cur
    sleep 0.2
  done
}
sleep 0.2
# The plant waits for every ECU, emulated or not: one left out with --without is
# expected from the bus (a real unit), up to the plant's --start-timeout.
EXPECT=VCU,HCU,MCU
# A scenario with scripted faults: every ECU applies its own (--faults); a scripted
# crash kills that process with SIGKILL, and the run goes on without it.
FAULTS=()
grep -q '^\[\[fault\]\]' "$SCENARIO" && FAULTS=(--faults "$SCENARIO")
PRIO_PLANT=(); PRIO_ECU=()
if [ "$RT" = auto ]; then
  RT=0
  [ "$CLOCK" = realtime ] && command -v chrt >/dev/null && chrt -f 51 true 2>/dev/null && RT=1
  [ $RT -eq 1 ] && echo "run.sh: real time on SCHED_FIFO (--no-rt for the ordinary scheduler)" >&2
fi
# The plant above the ECUs: every ECU waits for its sensor frames (with the ECUs above
# it, UML's one CPU held the plant back until the HCU timed out its pressure sensors,
# 4 of 6 runs).
[ "$RT" = 1 ] && { PRIO_PLANT=(--rt-priority 51); PRIO_ECU=(--rt-priority 50); }
"$BIN/plant" --scenario "$SCENARIO" --out "$OUT" --expect "$EXPECT" --clock "$CLOCK" "${PRIO_PLANT[@]}" > "$OUT/plant.stdout" 2> "$OUT/plant.stderr" &
PLANT=$!
PIDS+=($PLANT)
declare -A ECU_PID
for n in "${ECUS[@]:-}"; do
  [ -n "$n" ] || continue
  # --params: each ECU's calibration from the scenario ([params.vcu|hcu|mcu], the car's mass).
  "$BIN/$n" --clock "$CLOCK" --params "$SCENARIO" "${FAULTS[@]}" "${PRIO_ECU[@]}" 2> "$OUT/$n.stderr" &
  ECU_PID[$n]=$!
  PIDS+=($!)
done

status=0
while kill -0 "$PLANT" 2>/dev/null; do
  for n in "${!ECU_PID[@]}"; do
    if ! kill -0 "${ECU_PID[$n]}" 2>/dev/null; then
      wait "${ECU_PID[$n]}"; rc=$?
      if [ "$CLOCK" = lockstep ] && [ $rc -eq 0 ]; then
        # On the lockstep clock an ECU stops by itself when the plant ends the run.
        unset "ECU_PID[$n]"
        continue
      fi
      if [ ${#FAULTS[@]} -gt 0 ] && [ $rc -eq 137 ] && grep -q "scripted crash" "$OUT/$n.stderr"; then
        echo "run.sh: $n was killed by its scripted crash; the run goes on without it" >&2
        unset "ECU_PID[$n]"
        continue
      fi
      echo "run.sh: $n exited with status $rc before the scenario ended; stopping (its log: $OUT/$n.stderr)" >&2
      status=1
      break 2
    fi
  done
  sleep 0.2
done
if [ $status -eq 0 ]; then
  wait "$PLANT"; prc=$?
  if [ $prc -ne 0 ]; then
    echo "run.sh: the plant failed with status $prc (its log: $OUT/plant.stderr)" >&2
    grep '^error: ' "$OUT/plant.stderr" | sed 's/^/run.sh: plant: /' >&2
    status=1
  fi
fi
# Stop the nodes first (the log stops growing), then let candump write out its
# backlog, then stop candump.
NODES=()
for p in "${PIDS[@]:-}"; do [ -n "$p" ] && [ "$p" != "$CANDUMP" ] && NODES+=("$p"); done
for p in "${NODES[@]:-}"; do [ -n "$p" ] && kill -INT "$p" 2>/dev/null; done
for _ in $(seq 1 30); do
  alive=0
  for p in "${NODES[@]:-}"; do [ -n "$p" ] && kill -0 "$p" 2>/dev/null && alive=1; done
  [ $alive -eq 0 ] && break
  sleep 0.1
done
drain_log
cleanup
trap - EXIT INT TERM
cat "$OUT/plant.stdout"
"$BIN/conformance" "$OUT/bus.log" > "$OUT/conformance.txt"
echo "conformance report: $OUT/conformance.txt ($(tail -1 "$OUT/conformance.txt"))"

# How each node fared while the plant ran the scenario (up to the plant's "done": after
# it the plant is silent and the ECUs time it out, as they should), from each node's own
# log: the lines it showed plus those it held back ("N more ... not shown").
END_TS=$(grep -m1 -E 'Z( t=[^ ]*)?  INFO done ' "$OUT/plant.stderr" | cut -d' ' -f1)
[ -n "$END_TS" ] || END_TS=9999
count() { # FILE PATTERN: lines with PATTERN, plus N of 'N more "PATTERN' lines
  awk -v pat="$2" -v end="$END_TS" '$1 < end && index($0, pat) { if (match($0, /[0-9]+ more "/)) { split(substr($0, RSTART), a, " "); n += a[1] } else n++ } END { print n + 0 }' "$1"
}
before_end() { awk -v end="$END_TS" '$1 < end' "$1"; }
degraded=0
printf '\n  %-6s %9s %10s %9s\n' node timeouts fallbacks overruns
for n in plant "${ECUS[@]:-}"; do
  [ -n "$n" ] && [ -f "$OUT/$n.stderr" ] || continue
  f=$OUT/$n.stderr
  t=$(count "$f" 'input stale: timed out')
  case $n in
    vcu) fb=$(before_end "$f" | grep 'braking mode' | tail -n +2 | grep -c 'to=Conventional(InputInvalid)') ;;
    hcu) fb=$(before_end "$f" | grep -c 'mode change.*to=Fault') ;;
    plant) fb=$(count "$f" 'hardware fail-safe applies') ;;
    *) fb=0 ;;
  esac
  o=$(count "$f" 'cyclic task overran')
  printf '  %-6s %9s %10s %9s\n' "$n" "$t" "$fb" "$o"
  [ "$t" -eq 0 ] && [ "$fb" -eq 0 ] || degraded=1
done
if [ $degraded -eq 1 ]; then
  if [ ${#FAULTS[@]} -gt 0 ] || [ $ALLOW_DEGRADED -eq 1 ]; then
    echo "run.sh: degraded run (inputs timed out or a node fell back), as allowed"
  else
    echo "run.sh: NOT A CLEAN RUN: inputs timed out or a node fell back (table above); the results are not the car's. --allow-degraded to accept it" >&2
    [ $status -ne 0 ] || status=1
  fi
fi
exit $status
