# Inside User-Mode Linux (or natively): a lockstep run through scripts/run.sh, and 0.2 s
# after its tick 0, another "time master" puts three SIM_Sync frames on vcan0 (the run
# takes about 1.5 s there). The run is then not the
# in-process one: the plant must say what was on the bus and run.sh exit 1.
# Checked by tests/py/test_vcan.py.
set -u
bash scripts/run.sh scenarios/integrated.toml --clock lockstep --out out/foreign --bin bin > out/foreign.stdout 2> out/foreign.stderr &
r=$!
for _ in $(seq 1 300); do grep -q "tick 0" out/foreign/plant.stderr 2>/dev/null && break; sleep 0.02; done
sleep 0.2
for k in 1 2 3; do cansend vcan0 7F0#F401000000000000; sleep 0.05; done
wait $r
echo "run.sh exit status $?" > out/foreign.exit
sleep 0.5
echo "left: $(pidof plant vcu hcu mcu candump canlog | wc -w)" >> out/foreign.exit
