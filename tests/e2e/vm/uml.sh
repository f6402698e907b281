# tests/e2e/vm/uml.sh -- sourced by tests/e2e/vm/run: what every User-Mode Linux boot needs
# (checks of the packages and the kernel, the ptrace shim, the guest's command script, the
# kernel command line, stopping a VM, the console log on failure). Expects PROG HERE WORK
# INSTALL_HINT VCAN and die/say/vsay from run.

# ---------------------------------------------------------------- checks
UML=${VM_UML:-$(command -v linux.uml || echo /usr/bin/linux.uml)}
[ -x "$UML" ] || die "User-Mode Linux kernel not found ('$UML' is not an executable; Debian package user-mode-linux). $INSTALL_HINT"
for tool in busybox ip setsid tail awk; do
  command -v "$tool" >/dev/null 2>&1 || die "'$tool' not found. $INSTALL_HINT"
done
KVER=$("$UML" --version 2>/dev/null) || die "'$UML --version' failed: is it really a UML kernel? $INSTALL_HINT"
KVER=${KVER//[[:space:]]/}
"$UML" --showconfig 2>/dev/null | grep -qx 'CONFIG_HOSTFS=y' \
  || die "'$UML' ($KVER) has no built-in hostfs (CONFIG_HOSTFS=y): it cannot use the host's / as root. Use Debian's user-mode-linux package."
MODDIR=/usr/lib/uml/modules/$KVER/kernel
for m in fs/overlayfs/overlay net/can/can net/can/can-raw net/can/can-bcm net/can/can-gw \
         drivers/net/can/dev/can-dev drivers/net/can/vcan; do
  [ -f "$MODDIR/$m.ko" ] || die "UML kernel module $MODDIR/$m.ko missing (linux.uml is $KVER). $INSTALL_HINT"
done
case "$WORK" in
  /|/proc|/proc/*|/sys|/sys/*|/dev|/dev/*|/run|/run/*) die "repository root '$WORK' cannot be shared into the VM";;
  *[[:space:],\'\"\\]*) die "repository root '$WORK' contains whitespace, a comma, a quote or a backslash: not supported by the kernel command line / hostfs mount; move the checkout";;
esac
MEM=${VM_MEM:-2G}
[[ "$MEM" =~ ^[0-9]+[KMG]?$ ]] || { echo "$PROG: bad VM_MEM '$MEM' (e.g. 2G, 1536M)" >&2; exit 2; }

PASS=(CI PYTHONPATH)
while IFS= read -r v; do PASS+=("$v"); done < <(compgen -e | grep '^REMNANT_' || true)
VM_ENV=${VM_ENV:-}
for v in ${VM_ENV//,/ }; do
  [[ "$v" =~ ^[A-Za-z_][A-Za-z0-9_]*$ ]] || { echo "$PROG: bad variable name '$v' in VM_ENV" >&2; exit 2; }
  PASS+=("$v")
done

STATE_ROOT="$WORK/.vm"
mkdir -p "$STATE_ROOT" || die "cannot create $STATE_ROOT"
UMLDIR=${TMPDIR:-/tmp}/uml-vm-$(id -u)
mkdir -p "$UMLDIR"

# LD_PRELOAD shim for UML 6.1 on hosts with a large XSAVE area (AMX); a no-op elsewhere.
SHIM="$STATE_ROOT/umlfpfix.so"
if [ ! -f "$SHIM" ] || [ "$HERE/umlfpfix.c" -nt "$SHIM" ]; then
  command -v gcc >/dev/null 2>&1 || die "gcc not found (needed once to build $SHIM). $INSTALL_HINT"
  vsay "building $SHIM"
  gcc -O2 -shared -fPIC -o "$SHIM.tmp.$$" "$HERE/umlfpfix.c" -ldl \
    || die "building the UML ptrace shim $SHIM failed"
  mv -f "$SHIM.tmp.$$" "$SHIM"
fi

# ---------------------------------------------------------------- the guest's command script
q() { local s=${1//\'/\'\\\'\'}; printf "'%s'" "$s"; }

# write_cmd_sh FILE TERM CMD [ARGS...]: cd to the caller's cwd, the passed environment, exec CMD.
write_cmd_sh() {
  local file=$1 term=$2 v a
  shift 2
  {
    echo "export PATH=$(q "$PATH") HOME=$(q "${HOME:-/root}") LANG=C.UTF-8 TERM=$(q "$term") VM_GUEST=uml"
    for v in "${PASS[@]}"; do
      if [ -n "${!v+x}" ]; then echo "export $v=$(q "${!v}")"; fi
    done
    echo "cd $(q "$(pwd -P)") || exit 126"
    printf 'exec'
    for a in "$@"; do printf ' %s' "$(q "$a")"; done
    echo
  } > "$file"
}

# ---------------------------------------------------------------- boot
# uml_argv STATE UMID MODE: the kernel and its command line (into the array UML_ARGV).
uml_argv() {
  local quiet="quiet loglevel=3"
  [ "${VM_VERBOSE:-0}" = 1 ] && quiet=""
  # Skip the boot-time RAID6/XOR benchmarks (~0.9 s; nothing in the guest uses md/btrfs raid).
  # shellcheck disable=SC2206  # word splitting of the knobs is intended
  UML_ARGV=(env LD_PRELOAD="$SHIM" "$UML" mem="$MEM" umid="$2" uml_dir="$UMLDIR"
    root=/dev/root rootfstype=hostfs rootflags=/ ro init="$1/init"
    vm.work="$WORK" vm.state="$1" vm.vcan="$VCAN" vm.mode="$3"
    initcall_blacklist=raid6_select_algo,calibrate_xor_blocks $quiet ${VM_CMDLINE:-})
}

# stop_uml PID UMID: SIGTERM halts UML cleanly; SIGKILL of the main process alone would leave
# its helper processes behind, so the process group (setsid at launch) is killed after 5 s.
stop_uml() {
  local pid=$1 umid=$2 n=0 upid
  kill -0 "$pid" 2>/dev/null || return 0
  upid=$(cat "$UMLDIR/$umid/pid" 2>/dev/null || true)
  kill -TERM "$pid" ${upid:+"$upid"} 2>/dev/null || true
  while kill -0 "$pid" 2>/dev/null && [ $n -lt 25 ]; do sleep 0.2; n=$((n+1)); done
  kill -KILL -- "-$pid" 2>/dev/null || true
  kill -KILL "$pid" ${upid:+"$upid"} 2>/dev/null || true
}

# ---------------------------------------------------------------- failures
# show_log LOG KEPT: the console tail, on stderr.
show_log() {
  echo "---- last 40 lines of the VM console log ($1) ----" >&2
  tail -n 40 "$1" | tr -d '\r' >&2
  echo "---- end of console log (kept: $2) ----" >&2
}
# diagnose LOG: a hint for the known ways a boot fails.
diagnose() {
  if grep -q 'ptrace set fp regs failed' "$1"; then
    say "hint: UML cannot set FPU registers on this CPU; is the LD_PRELOAD shim $SHIM in use? (delete it to force a rebuild)"
  elif grep -qE 'check_ptrace|ptrace.*(failed|Operation not permitted)' "$1"; then
    say "hint: UML needs ptrace; a container/seccomp policy or kernel.yama.ptrace_scope may forbid it"
  elif grep -qE 'VFS: Unable to mount root|VM-INIT-FAIL: hostfs' "$1"; then
    say "hint: the UML kernel could not mount the host's / (or $WORK) through hostfs"
  elif grep -q 'Out of memory\|out of memory' "$1"; then
    say "hint: the guest ran out of memory; raise VM_MEM (now $MEM)"
  fi
}
