# Inside the guest (or natively): the VCU alone on vcan0 for about 3 s.
# Run by scripts/vcan-run.sh with the working directory laid out as
# bin/ scripts/ dbc/ out/. Checked on the host by tests/py/test_vcan.py.
set -u
fail() { echo "FAIL: $*"; exit 1; }

sh scripts/vcan-up.sh || fail "vcan-up.sh"
sh scripts/vcan-up.sh || fail "vcan-up.sh is not idempotent"
ip link show vcan0 | grep -q UP || fail "vcan0 is not up"

candump -r 33554432 -L vcan0 > out/vcu.log &
dump=$!
sleep 0.3
RUST_LOG=info bin/vcu --iface vcan0 2> out/vcu.stderr &
vcu=$!
sleep 3
kill -INT $vcu
wait $vcu
echo "vcu exit status $?" > out/vcu.exit
sleep 0.2
kill $dump 2>/dev/null
wait $dump 2>/dev/null

# A missing interface is one clear error and exit status 1.
bin/vcu --iface vcan9 2> out/missing.stderr
echo "missing-iface exit status $?" > out/missing.exit
bin/vcu --help > out/help.txt
echo "frames: $(wc -l < out/vcu.log)"
