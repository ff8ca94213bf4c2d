# Inside the guest (or natively): each of the five §5 scenarios in one process
# (`plant run`) and over vcan on the lockstep clock (scripts/run.sh --clock
# lockstep: plant, VCU, HCU, MCU as processes). Checked by tests/py/test_vcan.py:
# the summaries must be identical and the bus logs equal up to timestamps.
set -u
for s in variable-strength constant-strength conventional abs integrated; do
  bin/plant run scenarios/$s.toml --out out/ip-$s > out/ip-$s.stdout 2> out/ip-$s.stderr
  echo "ip $s $?" >> out/lockstep.exit
  bash scripts/run.sh scenarios/$s.toml --out out/ls-$s --clock lockstep --bin bin > out/ls-$s.stdout 2> out/ls-$s.stderr
  echo "ls $s $?" >> out/lockstep.exit
done
