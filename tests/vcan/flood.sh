# Inside the guest (or natively): plant, VCU, HCU and MCU on vcan0/vcan1 while
# cangen floods vcan0 with random 11-bit IDs, DLCs and payloads as fast as it
# can (-g 0, -i: keep going when the queue is full) from 1.5 s to 4.5 s. Checked by tests/py/test_vcan.py.
set -u
. ./lib.sh
fail() { echo "FAIL: $*"; exit 1; }
rss() { awk '/^VmRSS:/ {print $2}' "/proc/$1/status" 2>/dev/null || echo 0; }
sh scripts/vcan-up.sh || fail "vcan-up.sh"
# candump keeps its default receive buffer here: under the flood it cannot keep up and
# drops (the nodes' own counts are what the test reads); a 32 MiB buffer made it fall
# seconds behind instead, and the stop cut off the second marker and what followed it.
candump -L vcan0 > out/flood-vcan0.log &
d0=$!
sleep 0.3
start_car --speed-kmh 40 --brake 0:0,0.5:0,6:0.5
sleep 1.5
for pid in $v $h $m $p; do echo "$pid $(rss $pid)"; done > out/rss-before.txt
# 29-bit marker frames (cangen -I r sends 11-bit IDs only) mark the flood in the log.
ip -s link show vcan0 > out/vcan0-before.txt
cansend vcan0 1FFFFFF0#01
cangen vcan0 -g 0 -i -I r -L r -D r 2> out/cangen.stderr &
g=$!
sleep 3
kill $g
wait $g 2>/dev/null
# The end marker once candump has drained its full receive queue (test_vcan.py:
# FLOOD_MARKER_PAUSE_S), then repeated, each repeat carrying its index (02, 03, ...) and
# its send time written down (out/end-markers.txt, the guest's clock, as candump's
# timestamps): a queue still full drops the first ones, and the one kept is dated back
# to the first.
sleep 0.3
cansend vcan0 1FFFFFF0#02
echo "2 $(date +%s.%N)" > out/end-markers.txt
ip -s link show vcan0 > out/vcan0-after.txt
for k in 3 4 5 6; do
  sleep 0.1
  cansend vcan0 1FFFFFF0#0$k
  echo "$k $(date +%s.%N)" >> out/end-markers.txt
done
for pid in $v $h $m $p; do echo "$pid $(rss $pid)"; done > out/rss-after.txt
sleep 1
count_alive out/alive.txt
stop_car out/flood.exit
sleep 0.2
kill $d0
wait $d0 2>/dev/null
ip -s link show vcan0 > out/vcan0-stats.txt
echo "frames: $(wc -l < out/flood-vcan0.log)"
