#!/bin/sh
# PID 1 inside User-Mode Linux, started by tests/e2e/vm/run (which copies this file into the
# per-run state dir and passes init=<that copy>). The UML root is the host's / through hostfs,
# read-only. Kernel command line (set by run):
#   vm.work=DIR    host directory mounted read-write at the same path (the repository root)
#   vm.state=DIR   per-run state dir (inside DIR): holds cmd.sh, receives rc
#   vm.vcan=a,b    vcan interfaces to create (default vcan0)
#   vm.mode=M      cmd (default): run <state>/cmd.sh, stdin /dev/null, output on the console;
#                  shell: run <state>/cmd.sh on console line 1 (/dev/tty1, the operator's
#                  terminal) as its controlling tty, so Ctrl-C reaches the foreground command;
#                  agent: run <state>/agent, the command agent of a persistent VM (run --start)
# Writes the exit status of cmd.sh (or of the agent) to <state>/rc, halts.
# Lines starting with VM-INIT-READY / VM-CMD-EXIT / VM-INIT-FAIL are markers read by run.
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
die() { echo "VM-INIT-FAIL: $*"; sync; busybox poweroff -f; exit 1; }
# Every exec costs ~40 ms under UML: shell builtins are used wherever they can be.
mount -t proc proc /proc
WORK='' STATE='' VCAN=vcan0 MODE=cmd
read -r CMDLINE </proc/cmdline
for a in $CMDLINE; do
  case "$a" in
    vm.work=*) WORK=${a#vm.work=};;
    vm.state=*) STATE=${a#vm.state=};;
    vm.vcan=*) VCAN=${a#vm.vcan=};;
    vm.mode=*) MODE=${a#vm.mode=};;
  esac
done
[ -n "$WORK" ] || die "no vm.work= on the kernel command line"
[ -n "$STATE" ] || die "no vm.state= on the kernel command line"
command -v busybox >/dev/null || die "busybox not found in the host's PATH dirs (apt-get install busybox-static)"
command -v ip >/dev/null || die "ip not found (apt-get install iproute2)"
read -r KVER </proc/sys/kernel/osrelease
MODS=/usr/lib/uml/modules/$KVER/kernel
[ -d "$MODS" ] || die "no UML modules at $MODS (apt-get install user-mode-linux matching linux.uml $KVER)"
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
mkdir -p $R/dev/pts $R/dev/shm "$R$WORK"
mount -t devpts -o gid=5,mode=620,ptmxmode=666 devpts $R/dev/pts
mount -t tmpfs tmpfs $R/dev/shm
mount -t tmpfs tmpfs $R/run
mount -t hostfs -o "$WORK" hostfs "$R$WORK" || die "hostfs mount of $WORK (read-write) failed"
JOB=cmd.sh
[ "$MODE" = agent ] && JOB=agent
[ -f "$R$STATE/$JOB" ] || die "$STATE/$JOB not visible in the guest"
echo canvm > /proc/sys/kernel/hostname
# LCM's advice for UDP multicast: large socket receive buffers. 32 MiB: a small datagram on lo
# takes ~1-2 KiB of buffer, and a starved subscriber may face a backlog of tens of thousands of
# messages (two buses of 1024 channels: ~4000 messages per iteration).
echo 33554432 > /proc/sys/net/core/rmem_max
echo 33554432 > /proc/sys/net/core/rmem_default
# One "ip -batch" for all of it: lo up with multicast and a multicast route (LCM, UDP
# multicast on loopback), then each vcan: CAN FD (mtu 72), txqueuelen 1000, up.
IPCMDS="link set lo up multicast on
route add 224.0.0.0/4 dev lo"
OLDIFS=$IFS; IFS=,
# shellcheck disable=SC2086  # split the comma list on purpose
set -- $VCAN
IFS=$OLDIFS
for i in "$@"; do
  IPCMDS="$IPCMDS
link add dev $i mtu 72 txqueuelen 1000 type vcan
link set dev $i up"
done
echo "$IPCMDS" | ip -batch - || die "ip setup failed (lo multicast / vcan $VCAN):
$IPCMDS"
read -r up _ </proc/uptime
echo "VM-INIT-READY uptime=$up"
case "$MODE" in
  shell) chroot $R setsid -w -c /bin/sh "$STATE/cmd.sh" <>$R/dev/tty1 >&0 2>&0;;
  agent) chroot $R /bin/bash "$STATE/agent" "$STATE" </dev/null;;
  *) chroot $R /bin/sh "$STATE/cmd.sh" </dev/null;;
esac
rc=$?
echo "$rc" > "$R$STATE/rc"
read -r up _ </proc/uptime
echo "VM-CMD-EXIT rc=$rc uptime=$up"
busybox poweroff -f    # syncs first (no -n), so rc and the command's files reach the host
