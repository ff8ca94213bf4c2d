#!/usr/bin/env bash
# Run a command on a real Linux kernel with vcan, as an ordinary process: User-Mode Linux.
#
#   scripts/uml.sh COMMAND [ARG...]     e.g. scripts/uml.sh scripts/run.sh scenarios/integrated.toml
#   scripts/uml.sh --check              exit 0 when the harness can run here, else one line why
#   scripts/uml.sh --setup              install it (done by the first run anyway)
#
# For a host whose kernel has no CAN (a container, CI, WSL): User-Mode Linux is the Linux
# kernel built as a program. Its root file system is this host's own (hostfs), so the
# project's binaries, Python and can-utils run in place, in the caller's working directory,
# as root of that kernel. It boots in about a second; it has one CPU and slow system calls.
# Inside, the CAN modules are loaded and the DBCs' default interfaces (vcan0, vcan1) are up;
# scripts/vcan-up.sh creates more.
#
# Setup, once, into $EHB_UML_CACHE (default ${XDG_CACHE_HOME:-~/.cache}/ehb-emu/uml), all
# through apt from the Debian archive this machine's apt already uses, without touching the
# system's package state: user-mode-linux from Debian testing (forky; the 6.1 and 6.12 builds
# of bookworm and trixie die on CPUs with AMX state), glibc from trixie (that build needs
# >= 2.38), and patchelf to point the kernel binary at that glibc.
#
# The command's standard output and error are this script's; the kernel's console goes to
# $EHB_UML_CACHE/console.log when it fails. Environment passed in: PATH, HOME, TMPDIR, RUST_LOG,
# CARGO_TARGET_DIR and every EHB_* variable. EHB_UML_TIMEOUT (seconds, default none) ends the
# kernel after that long; EHB_UML_MEM (default 2G) its memory. EHB_UML_STALL=MS:EVERY (e.g.
# 30:0.7) stops the whole kernel, every process in it, for MS milliseconds every EVERY seconds,
# as a host that takes the CPU away does (SIGSTOP/SIGCONT of its process group): to try how a
# run lives through stalls.
#
# Exit status: the command's; 125 when the harness itself could not run (one line why).
set -euo pipefail

say() { echo "uml: $*" >&2; }
fail() { say "$*"; exit 125; }

CACHE=${EHB_UML_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/ehb-emu/uml}
ROOT=$(cd "$(dirname "$0")/.." && pwd)

usage() { sed -n '2,29p' "$0" | sed 's/^# \{0,1\}//'; }

# Why the harness cannot run here, or nothing.
why_not() {
  [ "$(uname -s)" = Linux ] && [ "$(uname -m)" = x86_64 ] || { echo "User-Mode Linux needs an x86_64 Linux host (this is $(uname -sm))"; return; }
  if [ -x "$CACHE/linux" ]; then return; fi
  command -v apt-get >/dev/null && command -v dpkg-deb >/dev/null \
    || { echo "User-Mode Linux is installed through apt (Debian or Ubuntu); this host has no apt-get/dpkg-deb"; return; }
  archive >/dev/null || { echo "no Debian archive in this machine's apt sources (/etc/apt/sources.list*)"; return; }
}

# The Debian archive this machine's apt uses.
archive() {
  local uri
  uri=$(awk '/^URIs:/ {print $2; exit}' /etc/apt/sources.list.d/*.sources 2>/dev/null || true)
  [ -n "$uri" ] || uri=$(awk '/^deb / {print $2; exit}' /etc/apt/sources.list 2>/dev/null || true)
  [ -n "$uri" ] || return 1
  case $uri in *debian*) ;; *) uri=http://deb.debian.org/debian ;; esac
  echo "$uri"
}

setup() {
  [ -x "$CACHE/linux" ] && return 0
  local reason; reason=$(why_not); [ -z "$reason" ] || fail "$reason"
  say "installing User-Mode Linux into $CACHE (once; about 40 MB from the Debian archive)"
  mkdir -p "$CACHE"
  local A=$CACHE/apt uri
  uri=$(archive)
  mkdir -p "$A/lists/partial" "$A/cache/archives/partial"
  printf 'deb %s trixie main\ndeb %s forky main\n' "$uri" "$uri" > "$A/sources.list"
  local O=(-o Dir::Etc::sourcelist="$A/sources.list" -o Dir::Etc::sourceparts=/dev/null
           -o Dir::State::Lists="$A/lists" -o Dir::Cache="$A/cache" -o Debug::NoLocking=1)
  apt-get "${O[@]}" update -qq >"$A/update.log" 2>&1 \
    || fail "apt-get update of the Debian archive $uri failed (see $A/update.log)"
  local D=$CACHE/debs; rm -rf "$D"; mkdir -p "$D"
  (cd "$D" && apt-get "${O[@]}" download user-mode-linux/forky libc6/trixie patchelf/trixie >"$A/download.log" 2>&1) \
    || fail "downloading user-mode-linux (forky), libc6 and patchelf (trixie) failed (see $A/download.log)"
  local X=$CACHE/x; rm -rf "$X"; mkdir -p "$X"
  for d in "$D"/*.deb; do dpkg-deb -x "$d" "$X"; done
  local L=$X/usr/lib/x86_64-linux-gnu
  [ -x "$X/usr/bin/linux.uml" ] || fail "the user-mode-linux package has no usr/bin/linux.uml"
  cp "$X/usr/bin/linux.uml" "$CACHE/linux.tmp"
  # patchelf from the same trixie glibc (it needs nothing the host must have).
  "$L/ld-linux-x86-64.so.2" --library-path "$L" "$X/usr/bin/patchelf" \
    --set-interpreter "$L/ld-linux-x86-64.so.2" --set-rpath "$L" "$CACHE/linux.tmp" \
    || fail "patchelf could not point linux.uml at the extracted glibc"
  mv "$CACHE/linux.tmp" "$CACHE/linux"
  say "installed: $(ls -d "$X"/usr/lib/uml/modules/* | xargs -n1 basename)"
}

case ${1:-} in
  ""|-h|--help) usage; [ -n "${1:-}" ] && exit 0; exit 2 ;;
  --check) r=$(why_not); [ -z "$r" ] || { echo "$r"; exit 1; }; exit 0 ;;
  --setup) setup; exit 0 ;;
esac

setup
K=$(ls -d "$CACHE"/x/usr/lib/uml/modules/*/kernel 2>/dev/null | head -1)
[ -n "$K" ] || fail "no kernel modules under $CACHE/x/usr/lib/uml/modules: remove $CACHE and run again"
command -v insmod >/dev/null || [ -x /sbin/insmod ] || fail "insmod is missing: apt-get install kmod"
command -v ip >/dev/null || fail "the ip command is missing: apt-get install iproute2"
STALL_MS= STALL_EVERY=
if [ -n "${EHB_UML_STALL:-}" ]; then
  [[ $EHB_UML_STALL =~ ^([0-9]+):([0-9]+(\.[0-9]+)?)$ ]] \
    || fail "EHB_UML_STALL is MS:EVERY (milliseconds, seconds), e.g. 30:0.7, not $EHB_UML_STALL"
  STALL_MS=${BASH_REMATCH[1]} STALL_EVERY=${BASH_REMATCH[2]}
fi

# One folder per run, so that several kernels can run at once (each has its own vcan0).
RUN=$(mktemp -d "${TMPDIR:-/tmp}/ehb-uml.XXXXXX")
UML_PID=
cleanup() {
  [ -z "$UML_PID" ] || kill -KILL -- "-$UML_PID" 2>/dev/null || true
  rm -rf "$RUN"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

{
  printf 'cd %q\n' "$PWD"
  for v in PATH HOME TMPDIR RUST_LOG CARGO_TARGET_DIR $(compgen -e | grep '^EHB_' || true); do
    [ -n "${!v+x}" ] && printf 'export %s=%q\n' "$v" "${!v}"
  done
  printf 'exec'; printf ' %q' "$@"; printf '\n'
} > "$RUN/cmd"

IFACES=$(sed -n 's/^BA_ "EhbDefaultInterface" "\([^"]*\)";.*/\1/p' "$ROOT"/dbc/*.dbc | sort -u | tr '\n' ' ')
cat > "$RUN/init" <<INIT
#!/bin/sh
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
mount -t proc proc /proc; mount -t sysfs sys /sys
mkdir -p /dev/shm 2>/dev/null; mount -t tmpfs tmpfs /dev/shm 2>/dev/null
ip link set lo up
for m in drivers/net/can/dev/can-dev net/can/can net/can/can-raw net/can/can-gw net/can/can-bcm drivers/net/can/vcan drivers/net/can/vxcan; do
  insmod $K/\$m.ko 2>/dev/null
done
for i in $IFACES; do ip link add dev \$i type vcan && ip link set up \$i; done
bash "$RUN/cmd" </dev/null >>"$RUN/stdout" 2>>"$RUN/stderr"
echo \$? > "$RUN/rc"
echo o > /proc/sysrq-trigger
INIT
chmod +x "$RUN/init"
: > "$RUN/stdout"; : > "$RUN/stderr"

# The command's output as it comes.
tail -s 0.1 -n +1 -f "$RUN/stdout" & T1=$!
tail -s 0.1 -n +1 -f "$RUN/stderr" >&2 & T2=$!

# UML ends by panicking once init has powered off ("Attempted to kill init"): harmless.
setsid "$CACHE/linux" mem="${EHB_UML_MEM:-2G}" seccomp=on quiet rootfstype=hostfs rootflags=/ rw \
  init="$RUN/init" con0=null,fd:1 con=null > "$RUN/console.log" 2>&1 < /dev/null &
UML_PID=$!
if [ -n "${EHB_UML_TIMEOUT:-}" ]; then
  ( sleep "$EHB_UML_TIMEOUT"; kill -KILL -- "-$UML_PID" 2>/dev/null ) & W=$!
fi
if [ -n "$STALL_MS" ]; then
  STALL_S=$(awk -v ms="$STALL_MS" 'BEGIN { printf "%.3f", ms / 1000 }')
  ( trap 'kill -CONT -- "-$UML_PID" 2>/dev/null; exit 0' TERM
    while sleep "$STALL_EVERY"; do
      kill -STOP -- "-$UML_PID" 2>/dev/null || exit 0
      sleep "$STALL_S"
      kill -CONT -- "-$UML_PID" 2>/dev/null || exit 0
    done ) & S=$!
fi
wait "$UML_PID" 2>/dev/null || true
UML_PID=
[ -z "${W:-}" ] || kill "$W" 2>/dev/null || true
[ -z "${S:-}" ] || kill "$S" 2>/dev/null || true
sleep 0.2; kill "$T1" "$T2" 2>/dev/null || true; wait "$T1" "$T2" 2>/dev/null || true
if [ ! -f "$RUN/rc" ]; then
  cp "$RUN/console.log" "$CACHE/console.log" 2>/dev/null || true
  if [ -n "${EHB_UML_TIMEOUT:-}" ]; then
    fail "the command did not finish within EHB_UML_TIMEOUT=${EHB_UML_TIMEOUT} s (kernel console: $CACHE/console.log)"
  fi
  fail "the kernel stopped before the command finished (console: $CACHE/console.log)"
fi
exit "$(cat "$RUN/rc")"
