# Inside the guest (or natively): plant, VCU, HCU and MCU as four processes on
# vcan0 (vehicle) and vcan1 (I/O) for about 4 s. Checked by tests/py/test_vcan.py.
set -u
fail() { echo "FAIL: $*"; exit 1; }
sh scripts/vcan-up.sh || fail "vcan-up.sh"
candump -r 33554432 -L vcan0 > out/all-vcan0.log &
d0=$!
candump -r 33554432 -L vcan1 > out/all-vcan1.log &
d1=$!
sleep 0.3
bin/plant --speed-kmh 40 --brake 0:0,0.5:0,4.8:1 2> out/plant.stderr &
p=$!
bin/hcu 2> out/hcu.stderr &
h=$!
bin/mcu 2> out/mcu.stderr &
m=$!
bin/vcu 2> out/vcu.stderr &
v=$!
sleep 4
for pid in $v $h $m $p; do kill -INT $pid; done
rc=0
for pid in $v $h $m $p; do wait $pid || rc=1; done
echo "exit statuses ok: $rc" > out/all.exit
sleep 0.2
kill $d0 $d1
wait $d0 $d1 2>/dev/null
echo "frames: $(cat out/all-vcan0.log out/all-vcan1.log | wc -l)"
