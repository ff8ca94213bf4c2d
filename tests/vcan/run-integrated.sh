# Inside the guest (or natively): scripts/run.sh runs the integrated scenario
# (paper §5.5) with the plant, VCU, HCU and MCU as processes on vcan, in real time.
# Checked by tests/py/test_vcan.py.
set -u
# run.sh exits 1 when the run was not clean (an input timed out, a node fell back): then
# once more, and the test says that a retry was used.
bash scripts/run.sh scenarios/integrated.toml --out out/run --bin bin > out/run.stdout 2> out/run.stderr
rc=$?
if [ $rc -ne 0 ]; then
  mv out/run out/run-first; mv out/run.stdout out/run-first.stdout; mv out/run.stderr out/run-first.stderr
  echo "first run: exit status $rc" > out/retry
  bash scripts/run.sh scenarios/integrated.toml --out out/run --bin bin > out/run.stdout 2> out/run.stderr
  rc=$?
fi
echo "run.sh exit status $rc" > out/run.exit
