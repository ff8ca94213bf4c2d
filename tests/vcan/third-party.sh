# Inside the guest (or natively): the integrated scenario through scripts/run.sh with the
# emulated MCU left out (--without mcu) and tests/py/third_party_mcu.py, an MCU written
# from docs/interface.md alone, in its place on SCHED_FIFO 50 (the ECUs' priority, as the
# document says). Five runs; checked by tests/py/test_vcan.py.
set -u
sh scripts/vcan-up.sh 2> out/vcan-up.stderr
PRIO=""
chrt -f 50 true 2>/dev/null && PRIO="chrt -f 50"
for k in 1 2 3 4 5; do
  $PRIO python3 third_party_mcu.py dbc > out/mcu$k.stdout 2> out/mcu$k.stderr &
  m=$!
  bash scripts/run.sh scenarios/integrated.toml --out out/run$k --bin bin --without mcu > out/run$k.stdout 2> out/run$k.stderr
  echo "run $k exit $?" >> out/runs.exit
  kill -INT $m
  wait $m
  echo "mcu $k exit $?" >> out/runs.exit
done
