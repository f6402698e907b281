#!/bin/sh
# PID 1 inside User-Mode Linux, started by tests/e2e/vm/run (which copies this file into the
# per-run state dir and passes init=<that copy>). The UML root is the host's / through hostfs,
# read-only. Kernel command line (set by run):
#   vm.work=DIR    host directory mounted read-write at the same path (the repository root)
#   vm.state=DIR   per-run state dir (inside DIR): holds cmd.sh, receives rc
#   vm.vcan=a,b    vcan interfaces to create (default vcan0)
# Runs <state>/cmd.sh, writes its exit status to <state>/rc, halts.
# Lines starting with VM-INIT-READY / VM-CMD-EXIT / VM-INIT-FAIL are markers read by run.
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
die() { echo "VM-INIT-FAIL: $*"; sync; busybox poweroff -f; exit 1; }
mount -t proc proc /proc
WORK= STATE= VCAN=vcan0
for a in $(cat /proc/cmdline); do
  case "$a" in
    vm.work=*) WORK=${a#vm.work=};;
    vm.state=*) STATE=${a#vm.state=};;
    vm.vcan=*) VCAN=${a#vm.vcan=};;
  esac
done
[ -n "$WORK" ] || die "no vm.work= on the kernel command line"
[ -n "$STATE" ] || die "no vm.state= on the kernel command line"
command -v busybox >/dev/null || die "busybox not found in the host's PATH dirs (apt-get install busybox-static)"
command -v ip >/dev/null || die "ip not found (apt-get install iproute2)"
MODS=/usr/lib/uml/modules/$(uname -r)/kernel
[ -d "$MODS" ] || die "no UML modules at $MODS (apt-get install user-mode-linux matching linux.uml $(uname -r))"
# No modprobe/autoload in UML: insmod everything in dependency order (vcan needs can-dev in 6.1).
for m in fs/overlayfs/overlay net/can/can net/can/can-raw net/can/can-bcm net/can/can-gw \
         drivers/net/can/dev/can-dev drivers/net/can/vcan; do
  busybox insmod "$MODS/$m.ko" || die "insmod $MODS/$m.ko"
done
# Writable root = overlay(read-only host /, tmpfs). Guest writes outside WORK vanish at halt.
mount -t tmpfs -o mode=755 tmpfs /run || die "tmpfs on /run"
mkdir -p /run/ovl/up /run/ovl/wk /run/ovl/root
mount -t overlay overlay -o lowerdir=/,upperdir=/run/ovl/up,workdir=/run/ovl/wk /run/ovl/root \
  || die "overlay root"
R=/run/ovl/root
mount -t proc proc $R/proc
mount -t sysfs sysfs $R/sys
mount -t devtmpfs devtmpfs $R/dev
mkdir -p $R/dev/pts $R/dev/shm
mount -t devpts -o gid=5,mode=620,ptmxmode=666 devpts $R/dev/pts
mount -t tmpfs tmpfs $R/dev/shm
mount -t tmpfs tmpfs $R/run
mkdir -p "$R$WORK"
mount -t hostfs -o "$WORK" hostfs "$R$WORK" || die "hostfs mount of $WORK (read-write) failed"
[ -f "$R$STATE/cmd.sh" ] || die "$STATE/cmd.sh not visible in the guest"
hostname canvm
ip link set lo up
ip link set lo multicast on              # LCM (UDP multicast) on loopback
ip route add 224.0.0.0/4 dev lo
for i in $(echo "$VCAN" | tr , ' '); do
  # mtu 72 = CAN FD; txqueuelen before "up" so the device gets a real qdisc (pfifo_fast, 1000).
  ip link add dev "$i" type vcan && ip link set "$i" mtu 72 && ip link set "$i" txqueuelen 1000 \
    && ip link set up "$i" || die "vcan $i"
done
echo "VM-INIT-READY uptime=$(cut -d' ' -f1 /proc/uptime)"
chroot $R /bin/sh "$STATE/cmd.sh" < /dev/null
rc=$?
echo "$rc" > "$R$STATE/rc.tmp" && mv "$R$STATE/rc.tmp" "$R$STATE/rc"
sync
echo "VM-CMD-EXIT rc=$rc uptime=$(cut -d' ' -f1 /proc/uptime)"
busybox poweroff -f
