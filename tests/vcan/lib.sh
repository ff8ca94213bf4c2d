# Sourced by the vcan test scripts (scripts/vcan-run.sh puts it beside them as lib.sh).

# start_car PLANT_ARGS...: the plant, HCU, MCU and VCU on the DBCs' default interfaces,
# each logging to out/NODE.stderr; sets p, h, m, v to their process IDs.
start_car() {
  bin/plant "$@" 2> out/plant.stderr &
  p=$!
  bin/hcu 2> out/hcu.stderr &
  h=$!
  bin/mcu 2> out/mcu.stderr &
  m=$!
  bin/vcu 2> out/vcu.stderr &
  v=$!
}

# count_alive FILE: how many of the four still run, into FILE.
count_alive() {
  alive=0
  for pid in $v $h $m $p; do kill -0 $pid 2>/dev/null && alive=$((alive + 1)); done
  echo "$alive" > "$1"
}

# stop_car FILE: SIGINT to each of the four, wait, and "exit statuses ok: 0" into FILE
# when every one exited 0 (1 otherwise).
stop_car() {
  for pid in $v $h $m $p; do kill -INT $pid; done
  rc=0
  for pid in $v $h $m $p; do wait $pid || rc=1; done
  echo "exit statuses ok: $rc" > "$1"
}
