# Inside the guest (or natively): does a tester delay the application? The integrated
# scenario through scripts/run.sh, N times quiet and N times while `diag` reads the VCU's,
# HCU's and MCU's identification and live values as fast as they answer (each request
# sent once the last is answered), alternating. Each run's conformance.json and
# summary.json are kept; docs/diagnostics.md reports the figures.
#   scripts/vcan-run.sh tests/vcan/diag-load.sh OUT        (N = 5; EHB_DIAG_RUNS overrides)
set -u
N=${EHB_DIAG_RUNS:-5}
sh scripts/vcan-up.sh 2> out/vcan-up.stderr
hammer() { # until out/stop exists: request after request to every ECU
  n=0
  while [ ! -e out/stop ]; do
    for e in vcu hcu mcu; do
      bin/diag $e 22F190 '22 F186' 1902FF > /dev/null 2>&1 && n=$((n + 3))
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
