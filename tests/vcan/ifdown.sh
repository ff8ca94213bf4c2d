# Inside User-Mode Linux (or natively): plant, VCU, HCU and MCU brake on vcan0/vcan1; 1.5 s
# in, vcan1 (the hardware I/O network) goes down for 1 s and comes back, as after a bus-off.
# Every node must run on (its inputs time out into its safe state), reopen the interface,
# log both events and stop cleanly on SIGINT. Checked by tests/py/test_vcan.py.
set -u
. ./lib.sh
fail() { echo "FAIL: $*"; exit 1; }
sh scripts/vcan-up.sh || fail "vcan-up.sh"
start_car --speed-kmh 40 --brake 0:0,0.5:0,6:0.5
sleep 1.5
ip link set vcan1 down
sleep 1
ip link set vcan1 up
sleep 1.5
count_alive out/alive.txt
candump -L -n 50 vcan1 > out/vcan1-after.log &
c=$!
sleep 0.5
kill $c 2>/dev/null
stop_car out/ifdown.exit
