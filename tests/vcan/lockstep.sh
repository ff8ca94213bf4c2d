# Inside the guest (or natively): each of the five §5 scenarios in one process
# (`plant run`) and over vcan on the lockstep clock (scripts/run.sh --clock
# lockstep: plant, VCU, HCU, MCU as processes). Checked by tests/py/test_vcan.py:
# the summaries must be identical and the bus logs equal up to timestamps.
# Then two scenarios with scripted faults (scenarios/faults/): each ECU applies
# its own (--faults); the HCU's scripted crash kills its process with SIGKILL.
set -u
for s in variable-strength constant-strength conventional abs integrated \
         faults/integrated-faults faults/variable-strength-hcu-crash; do
  # -v: the "in-process run done" line with its wall time (plant run is quiet by default).
  bin/plant -v run scenarios/$s.toml --out out/ip-$(basename $s) > out/ip-$(basename $s).stdout 2> out/ip-$(basename $s).stderr
  echo "ip $(basename $s) $?" >> out/lockstep.exit
  bash scripts/run.sh scenarios/$s.toml --out out/ls-$(basename $s) --clock lockstep --bin bin > out/ls-$(basename $s).stdout 2> out/ls-$(basename $s).stderr
  echo "ls $(basename $s) $?" >> out/lockstep.exit
done
# The speed benchmark without recording: the four processes alone (no candump,
# no run.sh), the integrated scenario on the lockstep clock.
for n in vcu hcu mcu; do bin/$n --clock lockstep --params scenarios/integrated.toml 2> out/bare-$n.stderr & done
bin/plant --scenario scenarios/integrated.toml --clock lockstep --out out/bare > out/bare.stdout 2> out/bare.stderr
echo "bare $?" >> out/lockstep.exit
wait
