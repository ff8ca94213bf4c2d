# Inside the guest (or natively): scripts/run.sh runs the integrated scenario
# (paper §5.5) with the plant, VCU, HCU and MCU as processes on vcan, in real time.
# Checked by tests/py/test_vcan.py.
set -u
# run.sh exits 1 when the run was not clean (an input timed out, a node fell back); the
# test retries a run that missed at most once.
bash scripts/run.sh scenarios/integrated.toml --out out/run --bin bin > out/run.stdout 2> out/run.stderr
echo "run.sh exit status $?" > out/run.exit
