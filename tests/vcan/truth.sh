# Inside User-Mode Linux (or natively): runs that went wrong must be told, by scripts/run.sh's
# exit status and its first line naming the node, the message and what. Each case writes
# out/CASE.{stdout,stderr,exit}. Checked by tests/py/test_vcan.py.
#   nomcu:  no MCU at all (--without mcu, nothing in its place);
#   badcrc: a fake MCU whose MCU_Status frames all fail the CRC (cangen, random payloads);
#   spoof:  a spoofer that follows VCU_BrakeCmd's counter and CRC, full demand for 1.5 s;
#   bounce: vcan1 down for 0.5 s mid-run (the recorder's candump stops with it).
set -u
. ./lib.sh
run() { # CASE ARGS...: run.sh on the integrated scenario
  c=$1; shift
  bash scripts/run.sh scenarios/integrated.toml --out out/$c --bin bin "$@" > out/$c.stdout 2> out/$c.stderr
  echo "run.sh exit status $?" > out/$c.exit
}
run nomcu --without mcu --start-timeout 1

cangen vcan0 -I 0A0 -L 8 -D r -g 10 &
g=$!
run badcrc --without mcu --start-timeout 1
kill $g

python3 spoof.py 3 1.5 > out/spoof.py.log 2>&1 &
s=$!
# The spoofer is ready (python-can and cantools loaded) before the run starts.
for _ in $(seq 1 300); do grep -q ready out/spoof.py.log 2>/dev/null && break; sleep 0.1; done
run spoof
wait $s

(sleep 3; ip link set vcan1 down; sleep 0.5; ip link set vcan1 up) &
run bounce
echo "left: $(pidof plant vcu hcu mcu candump canlog cangen | wc -w)" > out/left.txt
