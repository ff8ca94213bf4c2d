# Inside the guest (or natively): plant, VCU, HCU and MCU as four processes on
# vcan0 (vehicle) and vcan1 (I/O) for about 4 s. Checked by tests/py/test_vcan.py.
set -u
. ./lib.sh
fail() { echo "FAIL: $*"; exit 1; }
sh scripts/vcan-up.sh || fail "vcan-up.sh"
candump -r 33554432 -L vcan0 > out/all-vcan0.log &
d0=$!
candump -r 33554432 -L vcan1 > out/all-vcan1.log &
d1=$!
sleep 0.3
start_car --speed-kmh 40 --brake 0:0,0.5:0,4.8:1
sleep 4
stop_car out/all.exit
sleep 0.2
kill $d0 $d1
wait $d0 $d1 2>/dev/null
echo "frames: $(cat out/all-vcan0.log out/all-vcan1.log | wc -l)"
