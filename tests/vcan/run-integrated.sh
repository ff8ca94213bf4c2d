# Inside the guest (or natively): scripts/run.sh runs the integrated scenario
# (paper §5.5) with the plant, VCU, HCU and MCU as processes on vcan, in real time.
# Checked by tests/py/test_vcan.py.
set -u
bash scripts/run.sh scenarios/integrated.toml --out out/run --bin bin > out/run.stdout 2> out/run.stderr
echo "run.sh exit status $?" > out/run.exit
