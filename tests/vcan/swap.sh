# Inside the guest (or natively): a "real" HCU on other interfaces. The HCU runs
# on vcan2 (vehicle) and vcan3 (I/O), bridged to vcan0/vcan1 with cangw both
# ways, as a real ECU on another bus would be; scripts/run.sh --without hcu runs
# the plant, VCU and MCU on vcan0/vcan1 in real time and expects the HCU's frames
# from the bus. Checked by tests/py/test_vcan.py.
set -u
fail() { echo "FAIL: $*"; exit 1; }
sh scripts/vcan-up.sh vcan0 vcan1 vcan2 vcan3 || fail "vcan-up.sh"
for pair in "vcan0 vcan2" "vcan1 vcan3"; do
  set -- $pair
  cangw -A -s $1 -d $2 -e || fail "cangw $1 -> $2"
  cangw -A -s $2 -d $1 -e || fail "cangw $2 -> $1"
done
cangw -L > out/cangw.txt 2>&1
candump -r 33554432 -L vcan2 vcan3 > out/hcu-side.log &
d=$!
RT=""; chrt -f 50 true 2>/dev/null && RT="--rt-priority 50"
bin/hcu --iface vcan2 --io-iface vcan3 $RT 2> out/hcu.stderr &
h=$!
bash scripts/run.sh scenarios/integrated.toml --without hcu --allow-degraded --out out/swap --bin bin > out/swap.stdout 2> out/swap.stderr
echo "run.sh exit status $?" > out/swap.exit
kill -INT $h; wait $h; echo "hcu exit status $?" >> out/swap.exit
kill $d; wait $d 2>/dev/null
cangw -F
