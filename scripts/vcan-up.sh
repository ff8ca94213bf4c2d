#!/bin/sh
# Create and bring up the project's virtual CAN interfaces. Idempotent.
#
#   scripts/vcan-up.sh [IFACE...]
#
# Without arguments: every interface the DBCs name as their default
# (attribute EhbDefaultInterface: vcan0 for the vehicle network, vcan1 for the
# hardware I/O network). Loads the vcan module where it can. Exits non-zero
# with one sentence saying why, and what to do instead, when it cannot.
# POSIX sh.
set -u

say() { echo "vcan-up: $*" >&2; }
here=$(cd "$(dirname "$0")/.." && pwd)

if [ $# -eq 0 ]; then
  set -- $(sed -n 's/^BA_ "EhbDefaultInterface" "\([^"]*\)";.*/\1/p' "$here"/dbc/*.dbc | sort -u)
  [ $# -gt 0 ] || { say "no EhbDefaultInterface found in $here/dbc/*.dbc; name the interfaces: scripts/vcan-up.sh vcan0 vcan1"; exit 2; }
fi
for i in "$@"; do
  case $i in -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;; esac
done

command -v ip >/dev/null 2>&1 || { say "the ip command is missing: install iproute2"; exit 1; }

up() { ip link show "$1" 2>/dev/null | grep -q "[<,]UP[,>]"; }

missing=""
for i in "$@"; do up "$i" || missing="$missing $i"; done
[ -z "$missing" ] && { say "up:$(printf ' %s' "$@")"; exit 0; }

if [ "$(id -u)" -ne 0 ]; then
  say "creating$missing needs root: run sudo scripts/vcan-up.sh$(printf ' %s' "$@")"
  exit 1
fi

if [ ! -d /sys/module/vcan ]; then
  modprobe vcan 2>/dev/null || true
fi

for i in $missing; do
  if [ ! -e "/sys/class/net/$i" ]; then
    if ! err=$(ip link add dev "$i" type vcan 2>&1); then
      if [ ! -d /sys/module/vcan ] && ! grep -qw vcan /proc/modules 2>/dev/null; then
        say "this kernel has no vcan support (modprobe vcan failed, and ip says: $err): use a kernel with CONFIG_CAN_VCAN (any stock distribution kernel), or run it all in User-Mode Linux: scripts/uml.sh scripts/run.sh SCENARIO (no root needed)"
      else
        say "cannot create $i: $err"
      fi
      exit 1
    fi
  fi
  if ! err=$(ip link set up "$i" 2>&1); then
    say "cannot bring up $i: $err"
    exit 1
  fi
done
say "up:$(printf ' %s' "$@")"
