# Inside the guest (or natively): does a tester delay the application? The integrated
# scenario through scripts/run.sh, N times quiet and N times while `diag` reads the VCU's,
# HCU's and MCU's identification and live values as fast as they answer (each request
# sent once the last is answered), alternating. Each run's conformance.json and
# summary.json are kept; docs/diagnostics.md reports the figures.
#   scripts/vcan-run.sh tests/vcan/diag-load.sh OUT        (N = 5; EHB_DIAG_RUNS overrides)
set -u
N=${EHB_DIAG_RUNS:-5}
sh scripts/vcan-up.sh 2> out/vcan-up.stderr
REQS=$(for i in $(seq 1 20); do printf '22F190 220201 1902FF '; done)
hammer() { # until out/stop exists: request after request to every ECU, 60 per process
  n=0
  while [ ! -e out/stop ]; do
    for e in vcu hcu mcu; do
      bin/diag $e $REQS > out/diag-last.txt 2>&1
      n=$((n + $(grep -c '^< ' out/diag-last.txt)))
    done
  done
  echo "$n" > out/requests$1
}
for k in $(seq 1 "$N"); do
  for mode in quiet tester; do
    rm -f out/stop
    if [ $mode = tester ]; then hammer $k & h=$!; fi
    bash scripts/run.sh scenarios/integrated.toml --out out/$mode$k --bin bin > out/$mode$k.stdout 2> out/$mode$k.stderr
    echo "$mode $k exit $?" >> out/runs.exit
    touch out/stop
    if [ $mode = tester ]; then wait $h; fi
  done
done
