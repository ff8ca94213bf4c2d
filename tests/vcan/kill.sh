# Inside the guest (or natively): plant, VCU, HCU and MCU brake on vcan0/vcan1;
# each ECU in turn is killed with SIGKILL and a new process started 0.5 s later:
# the HCU at 2 s, the MCU at 3.5 s, the VCU at 5 s. Checked by tests/py/test_vcan.py.
set -u
fail() { echo "FAIL: $*"; exit 1; }
sh scripts/vcan-up.sh || fail "vcan-up.sh"
candump -L vcan0 > out/kill-vcan0.log &
d0=$!
sleep 0.3
bin/plant --speed-kmh 60 --brake 0:0,0.5:0,1.5:0.3 2> out/plant.stderr &
p=$!
bin/hcu 2> out/hcu.stderr &
h=$!
bin/mcu 2> out/mcu.stderr &
m=$!
bin/vcu 2> out/vcu.stderr &
v=$!
sleep 2
# Marker frames (29-bit, no node sends one) put each kill (#k1) and restart (#k2) in the log.
cansend vcan0 1FFFFFF1#11
kill -KILL $h; wait $h 2>/dev/null
sleep 0.5
cansend vcan0 1FFFFFF1#12
bin/hcu 2> out/hcu2.stderr &
h=$!
sleep 1
cansend vcan0 1FFFFFF1#21
kill -KILL $m; wait $m 2>/dev/null
sleep 0.5
cansend vcan0 1FFFFFF1#22
bin/mcu 2> out/mcu2.stderr &
m=$!
sleep 1
cansend vcan0 1FFFFFF1#31
kill -KILL $v; wait $v 2>/dev/null
sleep 0.5
cansend vcan0 1FFFFFF1#32
bin/vcu 2> out/vcu2.stderr &
v=$!
sleep 1
alive=0
for pid in $v $h $m $p; do kill -0 $pid 2>/dev/null && alive=$((alive + 1)); done
echo "$alive" > out/alive.txt
for pid in $v $h $m $p; do kill -INT $pid; done
rc=0
for pid in $v $h $m $p; do wait $pid || rc=1; done
echo "exit statuses ok: $rc" > out/kill.exit
sleep 0.2
kill $d0
wait $d0 2>/dev/null
echo "frames: $(wc -l < out/kill-vcan0.log)"
