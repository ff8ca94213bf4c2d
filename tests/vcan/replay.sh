# Inside the guest (or natively): canplayer replays a log that the memory
# bus's recorder wrote (in/membus.log, both networks) while candump records.
# Checked on the host by tests/py/test_vcan.py.
set -u
fail() { echo "FAIL: $*"; exit 1; }
sh scripts/vcan-up.sh || fail "vcan-up.sh"
candump -L vcan0 > out/replay-vcan0.log &
d0=$!
candump -L vcan1 > out/replay-vcan1.log &
d1=$!
sleep 0.3
canplayer -I in/membus.log || fail "canplayer could not read the recorder's log"
sleep 0.3
kill $d0 $d1
wait $d0 $d1 2>/dev/null
echo "replayed: $(wc -l < in/membus.log) in, $(cat out/replay-vcan0.log out/replay-vcan1.log | wc -l) out"
