# Inside the guest (or natively): plant, VCU, HCU and MCU on vcan0/vcan1 with the car at
# rest; udsoncan over can-isotp (uds_client.py) runs every service on every ECU, then the
# MCU is killed and the VCU's fault memory read, cleared and read again; isotpdump decodes
# the VCU's diagnostic traffic meanwhile; once the car stands, the HCU's valve and pump
# test. Checked by tests/py/test_diag.py.
set -u
. ./lib.sh
fail() { echo "FAIL: $*"; exit 1; }
sh scripts/vcan-up.sh || fail "vcan-up.sh"
candump -L vcan0 > out/diag-vcan0.log &
d0=$!
stdbuf -oL isotpdump -u -a -s 7e0 -d 7e8 -t a vcan0 > out/isotpdump.txt 2> out/isotpdump.stderr &
i0=$!
sleep 0.3
# The tester imported and connected before the car starts (on User-Mode Linux's one CPU,
# under the four real-time processes, Python's imports alone took longer than the stop).
rm -f go go.ready
python3 uds_client.py services out/services.json --after go > out/services.stdout 2> out/services.stderr &
t=$!
n=0
while [ ! -e go.ready ] && [ $n -lt 300 ]; do sleep 0.1; n=$((n + 1)); done
start_car
sleep 1
touch go
wait $t
echo "services exit $?" > out/client.exit
# The project's own tester: a positive, a negative, and a write after SecurityAccess.
bin/diag hcu 22F190 > out/diag-vin.txt 2>&1; echo "diag-vin exit $?" > out/diag.exit
bin/diag vcu '22 1234' > out/diag-nrc.txt 2>&1; echo "diag-nrc exit $?" >> out/diag.exit
bin/diag --unlock mcu '2E 0400 42C80000' 220400 > out/diag-write.txt 2>&1; echo "diag-write exit $?" >> out/diag.exit
kill -KILL $m; wait $m 2>/dev/null
sleep 1.5
python3 uds_client.py dtcs out/dtcs.json > out/dtcs.stdout 2> out/dtcs.stderr
echo "dtcs exit $?" >> out/client.exit
python3 uds_client.py routine out/routine.json > out/routine.stdout 2> out/routine.stderr
echo "routine exit $?" >> out/client.exit
m=$$
for pid in $v $h $p; do kill -INT $pid; done
rc=0
for pid in $v $h $p; do wait $pid || rc=1; done
echo "exit statuses ok: $rc" > out/stop.exit
sleep 0.2
kill $d0 $i0
wait $d0 $i0 2>/dev/null
echo "frames: $(wc -l < out/diag-vcan0.log)"
