# Inside the guest (or natively): scripts/run.sh runs the integrated scenario in
# real time; 2 s in, the HCU process is killed with SIGKILL (no scripted fault:
# a crash run.sh did not expect). run.sh must stop with a clear message, exit 1,
# and leave no process behind. Checked by tests/py/test_vcan.py.
set -u
bash scripts/run.sh scenarios/integrated.toml --out out/crash --bin bin > out/crash.stdout 2> out/crash.stderr &
r=$!
# Wait for the HCU process to run, then 2 s more.
for _ in $(seq 1 100); do pidof hcu >/dev/null && break; sleep 0.1; done
sleep 2
kill -KILL $(pidof hcu)
wait $r
echo "run.sh exit status $?" > out/crash.exit
sleep 0.5
echo "left: $(pidof plant vcu hcu mcu candump canlog | wc -w)" >> out/crash.exit
