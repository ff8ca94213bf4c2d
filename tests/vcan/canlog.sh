# Inside the guest (or natively): canlog against candump. Both record vcan0 and vcan1
# while cangen sends every kind of frame (standard and extended IDs, remote frames, CAN FD
# with and without bit-rate switch and error state); tests/py/test_vcan.py compares the
# two logs line for line per interface. Then a loss: canlog with a small receive buffer
# is stopped (SIGSTOP) while a burst floods vcan0, and must write the loss to --gaps.
set -u
sh scripts/vcan-up.sh 2> out/vcan-up.stderr
# CAN FD needs the interface's MTU at 72 (vcan takes it while down).
for i in vcan0 vcan1; do ip link set "$i" down; ip link set "$i" mtu 72; ip link set "$i" up; done
candump -L vcan0 vcan1 > out/candump.log 2> out/candump.stderr &
cd_pid=$!
bin/canlog vcan0 vcan1 > out/canlog.log 2> out/canlog.stderr &
cl_pid=$!
sleep 0.5
cangen vcan0 -n 300 -g 1 -p 10 &
g1=$!
cangen vcan1 -n 200 -g 1 -p 10 -e &
g2=$!
cangen vcan0 -n 200 -g 2 -p 10 -m &
g3=$!
cangen vcan1 -n 100 -g 2 -p 10 -R &
g4=$!
wait $g1 $g2 $g3 $g4
sleep 0.5
kill -INT $cd_pid $cl_pid
wait $cd_pid
wait $cl_pid
echo "canlog exit $?" > out/canlog.exit

# The loss: a 4 KiB receive buffer (the kernel doubles it and keeps at least its minimum),
# the recorder stopped while 2,000 frames go by, then 5 more.
bin/canlog -r 4096 vcan0 --gaps out/gaps.txt > out/lossy.log 2> out/lossy.stderr &
cl_pid=$!
sleep 0.5
kill -STOP $cl_pid
cangen vcan0 -n 2000 -g 0 -p 10
kill -CONT $cl_pid
sleep 0.3
# The kernel tells a socket's losses with the next frame queued on it.
cangen vcan0 -n 5 -g 10
sleep 0.3
kill -INT $cl_pid
wait $cl_pid
echo "lossy exit $?" >> out/canlog.exit
