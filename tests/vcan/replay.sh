# Inside the guest (or natively): canplayer replays a log that the memory
# bus's recorder wrote (in/membus.log, both networks) while candump records.
# Checked on the host by tests/py/test_vcan.py.
set -u
# candump -r: a 32 MiB receive buffer (root in the guest: SO_RCVBUFFORCE). The default one
# holds a few hundred frames; a candump descheduled for 0.1 s on the emulated CPU while
# canplayer replays 2 frames/ms lost 38 of 1139 frames once.
fail() { echo "FAIL: $*"; exit 1; }
sh scripts/vcan-up.sh || fail "vcan-up.sh"
candump -r 33554432 -L vcan0 > out/replay-vcan0.log &
d0=$!
candump -r 33554432 -L vcan1 > out/replay-vcan1.log &
d1=$!
sleep 0.3
canplayer -I in/membus.log || fail "canplayer could not read the recorder's log"
sleep 1
kill $d0 $d1
wait $d0 $d1 2>/dev/null
echo "replayed: $(wc -l < in/membus.log) in, $(cat out/replay-vcan0.log out/replay-vcan1.log | wc -l) out"
