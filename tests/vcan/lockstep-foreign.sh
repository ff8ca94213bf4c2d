# Inside User-Mode Linux (or natively): a lockstep run through scripts/run.sh, and 1.5 s
# in, another "time master" puts three SIM_Sync frames on vcan0. The run is then not the
# in-process one: the plant must say what was on the bus and run.sh exit 1.
# Checked by tests/py/test_vcan.py.
set -u
bash scripts/run.sh scenarios/integrated.toml --clock lockstep --out out/foreign --bin bin > out/foreign.stdout 2> out/foreign.stderr &
r=$!
for _ in $(seq 1 100); do pidof hcu >/dev/null && break; sleep 0.1; done
sleep 1.5
for k in 1 2 3; do cansend vcan0 7F0#F401000000000000; sleep 0.05; done
wait $r
echo "run.sh exit status $?" > out/foreign.exit
sleep 0.5
echo "left: $(pidof plant vcu hcu mcu candump | wc -w)" >> out/foreign.exit
