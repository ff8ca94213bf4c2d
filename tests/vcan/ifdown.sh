# Inside User-Mode Linux (or natively): plant, VCU, HCU and MCU brake on vcan0/vcan1; 1.5 s
# in, vcan1 (the hardware I/O network) goes down for 1 s and comes back, as after a bus-off.
# Every node must run on (its inputs time out into its safe state), reopen the interface,
# log both events and stop cleanly on SIGINT. Checked by tests/py/test_vcan.py.
set -u
fail() { echo "FAIL: $*"; exit 1; }
sh scripts/vcan-up.sh || fail "vcan-up.sh"
bin/plant --speed-kmh 40 --brake 0:0,0.5:0,6:0.5 2> out/plant.stderr &
p=$!
bin/hcu 2> out/hcu.stderr &
h=$!
bin/mcu 2> out/mcu.stderr &
m=$!
bin/vcu 2> out/vcu.stderr &
v=$!
sleep 1.5
ip link set vcan1 down
sleep 1
ip link set vcan1 up
sleep 1.5
alive=0
for pid in $v $h $m $p; do kill -0 $pid 2>/dev/null && alive=$((alive + 1)); done
echo "$alive" > out/alive.txt
candump -L -n 50 vcan1 > out/vcan1-after.log &
c=$!
sleep 0.5
kill $c 2>/dev/null
for pid in $v $h $m $p; do kill -INT $pid; done
rc=0
for pid in $v $h $m $p; do wait $pid || rc=1; done
echo "exit statuses ok: $rc" > out/ifdown.exit
