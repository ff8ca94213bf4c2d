#!/usr/bin/env bash
# Run a scenario with the plant and every ECU as separate processes on vcan.
#
#   scripts/run.sh SCENARIO [--out DIR] [--clock realtime|lockstep] [--without NODE]... [--bin DIR]
#                  [--rt|--no-rt] [--start-timeout S] [--allow-degraded] [--recorder canlog|candump]
#                  [--keys FILE] [--no-secoc]
#
# Brings up vcan0/vcan1 (scripts/vcan-up.sh), records both buses to DIR/bus.log
# (candump -L's format), starts `plant --scenario` and the ECUs (vcu, hcu, mcu; leave one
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
# --rt: every node on SCHED_FIFO (--rt-priority 50, the plant too), memory locked: the
#   default in real time where this user may (root, CAP_SYS_NICE or `ulimit -r`);
#   --no-rt: the ordinary scheduler.
# --start-timeout S: how long the plant waits for every ECU before it starts the scenario
#   without the ones it has not heard (default 10 s; a real unit that joins must send an
#   E2E-valid frame of one of its messages by then).
# --keys FILE: the key file every node takes (SecOC and SecurityAccess; default the
#   development keys of keys/dev.toml, not secret). --no-secoc: every node without SecOC
#   authentication (for a unit in place of an emulated one that does not speak it).
# --recorder: what writes DIR/bus.log: canlog (default; this project's, candump -L's lines
#   byte for byte, a batch of frames per system call) or candump (can-utils).
# In real time, once the car stands the plant keeps it on the bus (--hold) while run.sh
# stops the ECUs, so that no node times out an input of a node that is shutting down.
# Every node writes a stop report (DIR/NODE.report.json); after the results `verdict`
# judges the run from them, from the log's conformance report and from the recorder (which
# is restarted if candump stops, say when an interface goes down, and the gap recorded in
# DIR/recorder.txt): any input never received or timed out, frame rejected, fall-back,
# overrun, interface down, conformance problem or gap in the log within the scenario's run
# makes it not clean; the first line names the node, the message and what. run.sh then
# exits 1, unless --allow-degraded (or the scenario scripts faults, which are meant to
# degrade it).
# Exit codes: 0 done (and clean), 1 a node failed, the run failed or was not clean,
# 2 bad usage.
set -uo pipefail

die() { echo "run.sh: $1" >&2; exit "${2:-1}"; }
usage() { sed -n '2,/^[^#]/p' "$0" | sed -n 's/^# \{0,1\}//p'; }

ROOT=$(cd "$(dirname "$0")/.." && pwd)
SCENARIO=""
OUT=""
CLOCK=realtime
BIN=""
RT=auto
ALLOW_DEGRADED=0
START_TIMEOUT=10
RECORDER=canlog
WITHOUT=()
SECURITY=()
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
    --recorder) RECORDER=${2:-}; shift 2 || die "--recorder needs canlog or candump" 2 ;;
    --start-timeout) START_TIMEOUT=${2:-}; shift 2 || die "--start-timeout needs a number of seconds" 2 ;;
    --keys) [ -n "${2:-}" ] || die "--keys needs a key file" 2; [ -r "$2" ] || die "cannot read the key file $2" 2
            SECURITY+=(--keys "$2"); shift 2 ;;
    --no-secoc) SECURITY+=(--no-secoc); shift ;;
    -*) die "unknown option $1 (see --help)" 2 ;;
    *) [ -z "$SCENARIO" ] || die "give one scenario (see --help)" 2; SCENARIO=$1; shift ;;
  esac
done
[ -n "$SCENARIO" ] || { usage >&2; exit 2; }
[ -f "$SCENARIO" ] || die "no scenario file $SCENARIO" 2
echo "$START_TIMEOUT" | grep -Eq '^[0-9]+([.][0-9]+)?$' && awk -v s="$START_TIMEOUT" 'BEGIN { exit !(s > 0 && s <= 86400) }' \
  || die "--start-timeout takes a positive number of seconds up to 86400, not '$START_TIMEOUT'" 2
case $RECORDER in
  canlog|candump) ;;
  *) die "--recorder is canlog or candump, not $RECORDER" 2 ;;
esac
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
[ "$RECORDER" = canlog ] || command -v candump >/dev/null || die "candump is missing: install can-utils (or use --recorder canlog)"
sh "$ROOT/scripts/vcan-up.sh" || die "the vcan interfaces are not up (see above)"
if [ -z "$BIN" ]; then
  BIN=${CARGO_TARGET_DIR:-$ROOT/target}/release
  if [ ! -x "$BIN/plant" ] || [ ! -x "$BIN/vcu" ] || [ ! -x "$BIN/conformance" ] || [ ! -x "$BIN/verdict" ] || [ ! -x "$BIN/canlog" ]; then
    (cd "$ROOT" && cargo build --release -q -p vcu -p hcu -p mcu -p rig -p runtime -p canio) || die "cargo build failed"
  fi
fi
REC_BIN=()
[ "$RECORDER" = canlog ] && REC_BIN=(canlog)
for b in plant conformance verdict "${ECUS[@]}" "${REC_BIN[@]:-}"; do
  [ -n "$b" ] || continue [ -x "$BIN/$b" ] || die "no binary $BIN/$b"; done
NAME=$(sed -n 's/^name *= *"\(.*\)".*/\1/p' "$SCENARIO" | head -1)
[ -n "$OUT" ] || OUT=runs/${NAME:-run}-$(date +%s)
mkdir -p "$OUT" || die "cannot create $OUT"
# Checked now, not at the end: the results must have somewhere to go.
{ : > "$OUT/.writable" && rm -f "$OUT/.writable"; } 2>/dev/null || die "cannot write to $OUT" 2
rm -f "$OUT"/*.report.json "$OUT/.run-over" "$OUT/recorder.txt"

# nap S: sleep without a process (a read that times out on a pipe nobody writes, the
# output of a coprocess that only waits): the watch loop below wakes 20 times a second, and
# a fork and exec of sleep(1) each time is a cost the nodes feel on a machine with slow
# system calls (User-Mode Linux).
coproc NAPPER { read -r _; }
NAP_FD=${NAPPER[0]}
nap() { read -r -t "$1" -u "$NAP_FD" _ || true; }

PIDS=()
cleanup() {
  # The recorder takes TERM (a background subshell ignores INT), and ends its candump.
  [ -n "${CANDUMP:-}" ] && kill -TERM "$CANDUMP" 2>/dev/null
  for p in "${PIDS[@]:-}"; do [ -n "$p" ] && kill -INT "$p" 2>/dev/null; done
  sleep 0.3
  for p in "${PIDS[@]:-}"; do [ -n "$p" ] && kill -KILL "$p" 2>/dev/null; done
  [ -f "$OUT/.candump.pid" ] && kill -KILL "$(cat "$OUT/.candump.pid")" 2>/dev/null
  [ -n "${NAPPER_PID:-}" ] && kill "$NAPPER_PID" 2>/dev/null
  rm -f "$OUT/.candump.pid"
  wait 2>/dev/null
}
trap 'cleanup; exit 130' INT TERM
trap cleanup EXIT

# The recorder: candump -L's lines of both buses. A large receive buffer (-r, 32 MiB; root
# may exceed rmem_max): a lockstep run is as fast as the machine, and the recorder, writing
# a file, must not drop what it cannot keep up with. It is on SCHED_BATCH: a frame that
# comes does not preempt a node, the recorder takes what gathered at its next turn. It ends
# when an interface goes down ("read: Network is down"); it is restarted at once, and each
# stop (and each loss canlog sees: frames the kernel dropped) is a line of recorder.txt
# (`UNIX_SECONDS WHY`), so that a gap in the log is known, not silent.
record() {
  trap 'kill "$c" 2>/dev/null; exit 0' INT TERM
  if [ "$RECORDER" = canlog ]; then
    REC=("$BIN/canlog" -r 33554432 vcan0 vcan1 --gaps "$OUT/recorder.txt")
  else
    REC=(candump -r 33554432 -L vcan0 vcan1)
  fi
  BATCH=()
  command -v chrt >/dev/null && chrt --batch 0 true 2>/dev/null && BATCH=(chrt --batch 0)
  while :; do
    "${BATCH[@]}" "${REC[@]}" >> "$OUT/bus.log" 2>> "$OUT/candump.stderr" &
    c=$!
    echo "$c" > "$OUT/.candump.pid"
    wait "$c"
    echo "$(date +%s.%N) $(tail -n 1 "$OUT/candump.stderr" 2>/dev/null | tr -d '\n')" >> "$OUT/recorder.txt"
    sleep 0.05
  done
}
: > "$OUT/bus.log"
: > "$OUT/candump.stderr"
: > "$OUT/recorder.txt"
record &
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
# expected from the bus (a real unit), up to --start-timeout.
EXPECT=VCU,HCU,MCU
# A scenario with scripted faults: every ECU applies its own (--faults); a scripted
# crash kills that process with SIGKILL, and the run goes on without it.
FAULTS=()
grep -q '^\[\[fault\]\]' "$SCENARIO" && FAULTS=(--faults "$SCENARIO")
PRIO_PLANT=(); PRIO_ECU=()
if [ "$RT" = auto ]; then
  RT=0
  [ "$CLOCK" = realtime ] && command -v chrt >/dev/null && chrt -f 50 true 2>/dev/null && RT=1
  [ $RT -eq 1 ] && echo "run.sh: real time on SCHED_FIFO (--no-rt for the ordinary scheduler)" >&2
fi
# The plant at the ECUs' priority: above them it preempts a sender in the middle of its
# batch and wakes once per frame (UML, with SecOC's authenticators: 5 of 10 runs timed
# out the HCU's valve drive, none at one priority); below them the ECUs held the plant
# back until the HCU timed out its pressure sensors (4 of 6 runs).
[ "$RT" = 1 ] && { PRIO_PLANT=(--rt-priority 50); PRIO_ECU=(--rt-priority 50); }
# In real time: stop reports, and the car held on the bus once the run is over.
HOLD=(); PLANT_REPORT=()
if [ "$CLOCK" = realtime ]; then
  HOLD=(--hold "$OUT/.run-over")
  PLANT_REPORT=(--report "$OUT/plant.report.json")
fi
"$BIN/plant" --scenario "$SCENARIO" --out "$OUT" --expect "$EXPECT" --clock "$CLOCK" \
  --start-timeout "$START_TIMEOUT" "${HOLD[@]}" "${PLANT_REPORT[@]}" "${PRIO_PLANT[@]}" "${SECURITY[@]}" \
  > "$OUT/plant.stdout" 2> "$OUT/plant.stderr" &
PLANT=$!
PIDS+=($PLANT)
declare -A ECU_PID
for n in "${ECUS[@]:-}"; do
  [ -n "$n" ] || continue
  REPORT=()
  [ "$CLOCK" = realtime ] && REPORT=(--report "$OUT/$n.report.json")
  # --params: each ECU's calibration from the scenario ([params.vcu|hcu|mcu], the car's mass).
  "$BIN/$n" --clock "$CLOCK" --params "$SCENARIO" "${FAULTS[@]}" "${PRIO_ECU[@]}" "${REPORT[@]}" "${SECURITY[@]}" 2> "$OUT/$n.stderr" &
  ECU_PID[$n]=$!
  PIDS+=($!)
done

status=0
while kill -0 "$PLANT" 2>/dev/null && [ ! -e "$OUT/.run-over" ]; do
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
  nap 0.05
done
# The run is over (the plant holds the car, or it ended): stop the ECUs and the plant at
# once, the ECUs first, while every input they have is alive; the plant then writes the
# results. Then let candump write out its backlog, then stop it.
NODES=()
for p in "${ECU_PID[@]:-}"; do [ -n "$p" ] && NODES+=("$p"); done
[ ${#NODES[@]} -gt 0 ] && kill -INT "${NODES[@]}" 2>/dev/null
kill -INT "$PLANT" 2>/dev/null
for n in "${!ECU_PID[@]}"; do
  wait "${ECU_PID[$n]}"; rc=$?
  if [ $rc -ne 0 ] && [ $status -eq 0 ] && ! { [ $rc -eq 137 ] && grep -q "scripted crash" "$OUT/$n.stderr"; }; then
    echo "run.sh: $n exited with status $rc (its log: $OUT/$n.stderr)" >&2
    status=1
  fi
done
if [ $status -eq 0 ]; then
  wait "$PLANT"; prc=$?
  if [ $prc -ne 0 ]; then
    echo "run.sh: the plant failed with status $prc (its log: $OUT/plant.stderr)" >&2
    grep '^error: ' "$OUT/plant.stderr" | sed 's/^/run.sh: plant: /' >&2
    status=1
  fi
fi
drain_log
cleanup
trap - EXIT INT TERM
rm -f "$OUT/.run-over"
cat "$OUT/plant.stdout"
"$BIN/conformance" "$OUT/bus.log" --json "$OUT/conformance.json" > "$OUT/conformance.txt"
echo "conformance report: $OUT/conformance.txt ($(tail -1 "$OUT/conformance.txt"))"

# The verdict: in real time from the nodes' stop reports, the log and the recorder; on the
# lockstep clock (virtual time: no stop reports) from the log.
ALLOW=()
{ [ ${#FAULTS[@]} -gt 0 ] || [ $ALLOW_DEGRADED -eq 1 ]; } && ALLOW=(--allow-degraded)
REPORTS=()
if [ "$CLOCK" = realtime ]; then
  for n in plant "${ECUS[@]:-}"; do
    [ -n "$n" ] || continue
    if [ -f "$OUT/$n.report.json" ]; then
      REPORTS+=("$OUT/$n.report.json")
    elif ! grep -q "scripted crash" "$OUT/$n.stderr" 2>/dev/null; then
      echo "run.sh: $n wrote no stop report ($OUT/$n.report.json): it did not stop cleanly" >&2
      [ $status -ne 0 ] || status=1
    fi
  done
fi
echo
"$BIN/verdict" "${REPORTS[@]}" --log "$OUT/conformance.json" --recorder "$OUT/recorder.txt" "${ALLOW[@]}" > "$OUT/verdict.txt"
vrc=$?
cat "$OUT/verdict.txt"
if [ $vrc -ne 0 ]; then
  [ $vrc -eq 1 ] && echo "run.sh: NOT A CLEAN RUN: $(head -1 "$OUT/verdict.txt" | sed 's/^verdict: NOT A CLEAN RUN: //'); the results are not the car's (--allow-degraded to accept it)" >&2
  [ $vrc -eq 1 ] || echo "run.sh: verdict failed with status $vrc" >&2
  [ $status -ne 0 ] || status=1
fi
exit $status
