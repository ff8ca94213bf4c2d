#!/usr/bin/env bash
# Run a test script on real vcan inside a small QEMU guest.
#
#   scripts/guest-test.sh TEST_SCRIPT OUT_DIR [IN_DIR]
#
# Why: the development and CI machines run a kernel without CAN, so SocketCAN
# and vcan tests need a kernel of their own. This boots Debian's stock kernel
# (linux-image-amd64, downloaded with apt-get into a cache, never installed)
# with an initramfs of busybox, the CAN and 9p modules, can-utils and glibc,
# shares a folder with the guest over 9p, and runs TEST_SCRIPT there as
# `sh test.sh` with /mnt as its working directory:
#
#   /mnt/bin/       the project's release binaries (target/release/{vcu,hcu,mcu,plant,conformance})
#   /mnt/scripts/   this folder (vcan-up.sh, ...)
#   /mnt/dbc/       the DBC files
#   /mnt/scenarios/ the scenario files
#   /mnt/in/        a copy of IN_DIR, when given
#   /mnt/out/       whatever the test writes; copied to OUT_DIR afterwards
#
# The guest's console is saved to OUT_DIR/console.log. Exit status: the test
# script's, or 1 with one sentence saying which step failed.
#
# Where the host kernel itself has vcan (`ip link add type vcan` works, as
# root), the same test script runs natively instead: scripts/vcan-run.sh
# decides. Environment: EHB_GUEST_CACHE (default .cache/guest),
# EHB_GUEST_TIMEOUT seconds (default 300), EHB_GUEST_MEM MiB (default 1024),
# EHB_GUEST_ACCEL (default tcg; kvm where a KVM guest works, which it does not
# on our machines), EHB_GUEST_QEMU_ARGS (more qemu-system-x86_64 options) and
# EHB_GUEST_KERNEL_ARGS (more kernel command line, e.g. "clocksource=tsc
# tsc=reliable": the guest picks hpet otherwise; it changed nothing measurable).
# Tried here for issue 5's real-time timing: `-icount shift=0,sleep=on` and
# `-icount shift=auto,sleep=off` (an instruction-counted guest clock, immune
# to the host's scheduling): the guest did not boot within 800 s and 100 s.
set -euo pipefail

die() { echo "guest-test: $*" >&2; exit 1; }

[ $# -eq 2 ] || [ $# -eq 3 ] || die "usage: scripts/guest-test.sh TEST_SCRIPT OUT_DIR [IN_DIR]"
ROOT=$(cd "$(dirname "$0")/.." && pwd)
TEST=$(realpath "$1") || die "no test script $1"
OUT=$2
IN=${3:-}
[ -z "$IN" ] || [ -d "$IN" ] || die "no input folder $IN"
[ -f "$TEST" ] || die "no test script $TEST"
CACHE=${EHB_GUEST_CACHE:-$ROOT/.cache/guest}
TIMEOUT=${EHB_GUEST_TIMEOUT:-300}
MEM=${EHB_GUEST_MEM:-1024}

for tool in qemu-system-x86_64 cpio gzip dpkg-deb apt-get apt-cache ldd; do
  command -v "$tool" >/dev/null || die "$tool is missing: apt-get install qemu-system-x86 cpio dpkg apt (see .ci/run)"
done
[ -x /bin/busybox ] && file -L /bin/busybox 2>/dev/null | grep -q 'statically linked' \
  || die "/bin/busybox must be the static busybox: apt-get install busybox-static"
for tool in candump cansend cangen canplayer cangw canbusload; do
  command -v "$tool" >/dev/null || die "$tool is missing: apt-get install can-utils"
done

# 1. The kernel and its modules, from Debian's package, cached.
mkdir -p "$CACHE"
KPKG=$(apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/ {print $2; exit}')
[ -n "$KPKG" ] || die "cannot resolve linux-image-amd64 to a kernel package: run apt-get update"
KDIR=$CACHE/$KPKG
if [ ! -d "$KDIR/boot" ]; then
  echo "guest-test: downloading $KPKG into $CACHE" >&2
  rm -rf "$KDIR.tmp" && mkdir -p "$KDIR.tmp"
  (cd "$KDIR.tmp" && apt-get download "$KPKG" >/dev/null 2>&1) || die "apt-get download $KPKG failed"
  dpkg-deb -x "$KDIR.tmp"/*.deb "$KDIR.tmp/x" || die "dpkg-deb -x of $KPKG failed"
  mv "$KDIR.tmp/x" "$KDIR" && rm -rf "$KDIR.tmp"
fi
VMLINUZ=$(ls "$KDIR"/boot/vmlinuz-* | head -1)
MODDIR=$(ls -d "$KDIR"/lib/modules/* | head -1)
[ -f "$VMLINUZ" ] && [ -d "$MODDIR" ] || die "kernel package $KPKG has no vmlinuz or modules"

# 2. The initramfs: busybox, modules, can-utils, glibc.
WORK=$(mktemp -d "${TMPDIR:-/tmp}/ehb-guest.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
IRD=$WORK/initrd
mkdir -p "$IRD"/{bin,sbin,usr/bin,lib/modules,lib64,proc,sys,dev,mnt,tmp,etc,run}
cp /bin/busybox "$IRD/bin/busybox"
# Load order matters: can-dev before vcan; can before can-raw, can-bcm, can-gw; the virtio and 9p chain last.
MODS="can-dev vcan can can-raw can-bcm can-gw virtio_ring virtio virtio_pci_modern_dev virtio_pci_legacy_dev virtio_pci netfs fscache 9pnet 9pnet_virtio 9p"
for m in $MODS; do
  f=$(find "$MODDIR" -name "$m.ko" -o -name "$m.ko.xz" | head -1)
  if [ -z "$f" ]; then
    grep -q "/$m.ko" "$MODDIR/modules.builtin" || die "module $m is neither in $KPKG nor built in"
    continue
  fi
  case $f in *.xz) xz -dc "$f" > "$IRD/lib/modules/$m.ko" ;; *) cp "$f" "$IRD/lib/modules/$m.ko" ;; esac
done
BINS=""
for tool in candump cansend cangen canplayer cangw canbusload bash; do
  cp "$(command -v $tool)" "$IRD/usr/bin/"
  BINS="$BINS $(command -v $tool)"
done
for b in "$ROOT"/target/release/{vcu,hcu,mcu,plant,conformance}; do
  [ -x "$b" ] && BINS="$BINS $b"
done
for lib in $(ldd $BINS 2>/dev/null | awk '/=> \// {print $3} /^[ \t]*\/[^ ]*ld-linux/ {print $1}' | sort -u); do
  mkdir -p "$IRD$(dirname "$lib")"
  cp -L "$lib" "$IRD$lib"
done
[ -e "$IRD/lib64/ld-linux-x86-64.so.2" ] || die "the dynamic loader was not found by ldd"
cat > "$IRD/init" <<'EOF'
#!/bin/busybox sh
/bin/busybox --install -s /bin
export PATH=/usr/bin:/bin:/sbin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
mount -t tmpfs tmp /tmp
for m in MODS_PLACEHOLDER; do
  [ -f /lib/modules/$m.ko ] || continue
  insmod /lib/modules/$m.ko || echo "GUEST: insmod $m failed"
done
ip link set lo up
echo "===GUEST-BOOTED==="
if ! mount -t 9p -o trans=virtio,version=9p2000.L,msize=262144 host0 /mnt; then
  echo "===GUEST-RC=97==="
  poweroff -f
fi
cd /mnt
sh ./test.sh > /mnt/out/test.log 2>&1
rc=$?
echo "===GUEST-TEST-LOG-BEGIN==="
cat /mnt/out/test.log
echo "===GUEST-TEST-LOG-END==="
sync
echo "===GUEST-RC=$rc==="
poweroff -f
EOF
sed -i "s/MODS_PLACEHOLDER/$MODS/" "$IRD/init"
chmod +x "$IRD/init"
(cd "$IRD" && find . | cpio -o -H newc --quiet | gzip -1) > "$WORK/initrd.gz" || die "cannot pack the initramfs"

# 3. The shared folder.
SHARE=$WORK/share
mkdir -p "$SHARE"/{bin,out}
for b in "$ROOT"/target/release/{vcu,hcu,mcu,plant,conformance}; do
  [ -x "$b" ] && cp "$b" "$SHARE/bin/"
done
cp -r "$ROOT/scripts" "$ROOT/dbc" "$ROOT/scenarios" "$SHARE/"
cp "$TEST" "$SHARE/test.sh"
[ -z "$IN" ] || cp -r "$IN" "$SHARE/in"

# 4. Boot. TCG: /dev/kvm exists on these machines but a KVM guest hangs.
mkdir -p "$OUT"
CONSOLE=$OUT/console.log
echo "guest-test: booting $KPKG for $(basename "$TEST") (timeout ${TIMEOUT}s)" >&2
set +e
timeout --foreground -k 10 "$TIMEOUT" qemu-system-x86_64 -accel "${EHB_GUEST_ACCEL:-tcg}" ${EHB_GUEST_QEMU_ARGS:-} -m "$MEM" -smp 2 -nographic -no-reboot \
  -kernel "$VMLINUZ" -initrd "$WORK/initrd.gz" \
  -append "console=ttyS0 quiet panic=-1 ${EHB_GUEST_KERNEL_ARGS:-}" \
  -virtfs "local,path=$SHARE,mount_tag=host0,security_model=none,id=host0" \
  </dev/null >"$CONSOLE" 2>&1
qrc=$?
set -e
cp -r "$SHARE/out/." "$OUT/" 2>/dev/null || true
[ $qrc -eq 124 ] && die "the guest did not finish within ${TIMEOUT}s (console: $CONSOLE)"
grep -q '===GUEST-BOOTED===' "$CONSOLE" || die "the guest did not boot (qemu exit $qrc; console: $CONSOLE)"
rc=$(sed -n 's/.*===GUEST-RC=\([0-9]*\)===.*/\1/p' "$CONSOLE" | tail -1)
[ -n "$rc" ] || die "the guest stopped before the test finished (console: $CONSOLE)"
[ "$rc" = 97 ] && die "the guest could not mount the shared folder over 9p (console: $CONSOLE)"
if [ "$rc" != 0 ]; then
  echo "guest-test: $(basename "$TEST") failed in the guest with status $rc; its log:" >&2
  sed -n '/===GUEST-TEST-LOG-BEGIN===/,/===GUEST-TEST-LOG-END===/p' "$CONSOLE" | sed '1d;$d' >&2
  exit "$rc"
fi
echo "guest-test: $(basename "$TEST") passed; output in $OUT" >&2
