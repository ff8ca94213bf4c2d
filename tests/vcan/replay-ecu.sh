# Inside the guest (or natively): the emulated HCU binary as the unit under test of
# `plant replay --realtime`: the plant plays an in-process recording (in/bus.log) on
# vcan0/vcan1 to it and compares what it sends with the recording's HCU frames.
# Checked on the host by tests/py/test_vcan.py.
set -u
fail() { echo "FAIL: $*"; exit 1; }
sh scripts/vcan-up.sh || fail "vcan-up.sh"
RT=""; chrt -f 50 true 2>/dev/null && RT="--rt-priority 50"
N=$(cat in/replays 2>/dev/null || echo 3)
for k in $(seq 1 "$N"); do
  # A fresh HCU for each replay: its SecOC epoch starts from the log's.
  # The recording's calibration: the in-process run took the scenario's [params.hcu].
  bin/hcu $RT --params scenarios/integrated.toml 2> out/hcu-$k.stderr &
  h=$!
  sleep 0.3
  bin/plant replay in/bus.log --ecu hcu --realtime $RT --out out/replay-$k > out/replay-$k.stdout 2> out/replay-$k.stderr
  echo "exit $?" > out/replay-$k.exit
  kill -INT $h; wait $h
done
