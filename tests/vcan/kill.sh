# Inside the guest (or natively): plant, VCU, HCU and MCU brake on vcan0/vcan1;
# each ECU in turn is killed with SIGKILL and a new process started 0.5 s later:
# the HCU at 2 s, the MCU at 3.5 s, the VCU at 5 s. Checked by tests/py/test_vcan.py.
set -u
. ./lib.sh
fail() { echo "FAIL: $*"; exit 1; }
sh scripts/vcan-up.sh || fail "vcan-up.sh"
candump -r 33554432 -L vcan0 > out/kill-vcan0.log &
d0=$!
sleep 0.3
start_car --speed-kmh 60 --brake 0:0,0.5:0,1.5:0.3
sleep 2
# Kill one ECU with SIGKILL, start a new process 0.5 s later. Marker frames (29-bit,
# no node sends one) put each kill (#k1) and restart (#k2) in the log.
# Runs in this shell (not a subshell), so that the new process stays our child.
cycle() { # NUMBER NAME PID; sets $new to the new process's PID
  cansend vcan0 1FFFFFF1#${1}1
  kill -KILL $3; wait $3 2>/dev/null
  sleep 0.5
  cansend vcan0 1FFFFFF1#${1}2
  bin/$2 2> out/${2}2.stderr &
  new=$!
}
cycle 1 hcu $h; h=$new; sleep 1
cycle 2 mcu $m; m=$new; sleep 1
cycle 3 vcu $v; v=$new; sleep 1
count_alive out/alive.txt
stop_car out/kill.exit
sleep 0.2
kill $d0
wait $d0 2>/dev/null
echo "frames: $(wc -l < out/kill-vcan0.log)"
