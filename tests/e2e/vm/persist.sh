# tests/e2e/vm/persist.sh -- sourced by tests/e2e/vm/run: the persistent VM
# (--start, --attach, --status, --stop). Expects run's NAME VMDIR VCAN and uml.sh's helpers.
#
# A persistent VM is one UML kernel booted in vm.mode=agent: its PID 1 runs vm-agent.sh,
# which takes jobs from VMDIR/jobs (shared through hostfs). State, in VMDIR = WORKDIR/.vm/vm.NAME:
#   pid umid vcan   the UML main process, its umid (in its command line), the interfaces
#   bell            FIFO held open by UML as console line 1: a line written there wakes the agent
#   ready           written by the agent once it listens; console.log: the guest's console
#   jobs/ID/        one --attach: cmd.sh, out, err, rc (see vm-agent.sh)

BOOT_LIMIT=120   # seconds for --start to see the agent ready

vm_load() {   # VPID, VUMID from VMDIR; fails when there is no state
  VPID='' VUMID=''
  [ -d "$VMDIR" ] || return 1
  read -r VPID <"$VMDIR/pid" 2>/dev/null || true
  read -r VUMID <"$VMDIR/umid" 2>/dev/null || true
  return 0
}
vm_alive() {  # the recorded pid is still that UML kernel (not a reused pid)
  [ -n "$VPID" ] && [ -n "$VUMID" ] && grep -qzx "umid=$VUMID" "/proc/$VPID/cmdline" 2>/dev/null
}
name_opt() { [ "$NAME" = default ] || printf ' --name %s' "$NAME"; }
vm_ring() { echo "${1:-job}" 1<>"$VMDIR/bell"; }   # <> never blocks on a FIFO

# vm_reap: kill whatever is left of this VM (UML's helper processes survive a SIGKILL of its
# main process; they carry the same command line, so its unique umid= names them), drop state.
vm_reap() {
  local p
  if [ -n "$VUMID" ]; then
    for p in /proc/[0-9]*; do
      grep -qzx "umid=$VUMID" "$p/cmdline" 2>/dev/null && kill -KILL "${p#/proc/}" 2>/dev/null
    done
    rm -rf "${UMLDIR:?}/$VUMID"
  fi
  if [ "${VM_KEEP:-0}" = 1 ] && [ -d "$VMDIR" ]; then
    rm -rf "$VMDIR.kept"; mv "$VMDIR" "$VMDIR.kept"; say "state kept in $VMDIR.kept"
  else
    rm -rf "$VMDIR"
  fi
}

persist_start() {
  local n=0
  if vm_load; then
    if vm_alive; then say "VM '$NAME' is already running (pid $VPID)"; return 1; fi
    say "VM '$NAME': cleaned up the stale state of a VM that died without --stop (pid ${VPID:-?})"
    VM_KEEP=0 vm_reap
  fi
  mkdir "$VMDIR" 2>/dev/null || die "another --start of VM '$NAME' is under way ($VMDIR exists)"
  mkdir "$VMDIR/jobs"
  mkfifo "$VMDIR/bell"
  cp "$HERE/uml-init.sh" "$VMDIR/init" && chmod 755 "$VMDIR/init"
  cp "$HERE/vm-agent.sh" "$VMDIR/agent"
  VUMID="remnant-vm-$NAME-$$"
  echo "$VUMID" >"$VMDIR/umid"
  echo "$VCAN" >"$VMDIR/vcan"
  uml_argv "$VMDIR" "$VUMID" agent
  vsay "WORKDIR=$WORK state=$VMDIR umid=$VUMID mem=$MEM vcan=$VCAN"
  # setsid: a session and process group of its own, so the VM outlives this shell and its
  # terminal; console line 1 reads the doorbell FIFO (fd 3).
  setsid "${UML_ARGV[@]}" con0=null,fd:1 con1=fd:3,null con=null \
    3<>"$VMDIR/bell" </dev/null >"$VMDIR/console.log" 2>&1 &
  VPID=$!
  disown "$VPID" 2>/dev/null || true
  echo "$VPID" >"$VMDIR/pid"
  # Interrupted while it boots: no half-started VM is left behind.
  trap 'say "interrupted: stopping VM '"'"'$NAME'"'"'"; stop_uml "$VPID" "$VUMID"; VM_KEEP=0 vm_reap; exit 130' INT TERM HUP
  until [ -s "$VMDIR/ready" ]; do
    if ! kill -0 "$VPID" 2>/dev/null || [ $n -ge $((BOOT_LIMIT * 10)) ]; then
      [ $n -ge $((BOOT_LIMIT * 10)) ] && say "TIMEOUT: VM '$NAME' not ready after ${BOOT_LIMIT}s"
      say "ERROR: VM '$NAME' did not come up (exit 125)"
      diagnose "$VMDIR/console.log"
      cp "$VMDIR/console.log" "$VMDIR.failed.log" 2>/dev/null || true
      show_log "$VMDIR/console.log" "$VMDIR.failed.log"
      stop_uml "$VPID" "$VUMID"; VM_KEEP=0 vm_reap
      exit 125
    fi
    sleep 0.1; n=$((n + 1))
  done
  trap - INT TERM HUP
  # The pid UML records itself (the same unless setsid had to fork).
  if read -r n <"$UMLDIR/$VUMID/pid" 2>/dev/null && [[ "$n" =~ ^[0-9]+$ ]] && [ "$n" != "$VPID" ]; then
    VPID=$n; echo "$VPID" >"$VMDIR/pid"
  fi
  say "VM '$NAME' is running (pid $VPID, $VCAN up); run commands in it with: $PROG --attach$(name_opt) CMD"
}

persist_status() {
  local vc=''
  vm_load || { echo "VM '$NAME': not running"; return 1; }
  read -r vc <"$VMDIR/vcan" 2>/dev/null || true
  if vm_alive; then
    echo "VM '$NAME': running (pid $VPID, interfaces $vc, state $VMDIR)"
    return 0
  fi
  echo "VM '$NAME': not running (stale state of pid ${VPID:-?}, a VM that died without --stop; the next --start cleans it)"
  return 1
}

persist_stop() {
  local n=0
  vm_load || { say "VM '$NAME' is not running"; return 1; }
  if ! vm_alive; then
    say "VM '$NAME' was not running (pid ${VPID:-?} gone); cleaned its stale state"
    vm_reap
    return 1
  fi
  : >"$VMDIR/halt"
  vm_ring halt
  # The agent stops every guest process (SIGTERM, up to 1 s, SIGKILL), then PID 1 syncs and powers off.
  while kill -0 "$VPID" 2>/dev/null && [ $n -lt 100 ]; do sleep 0.1; n=$((n + 1)); done
  if kill -0 "$VPID" 2>/dev/null; then
    say "VM '$NAME' did not halt within 10 s: stopping its kernel"
    stop_uml "$VPID" "$VUMID"
  fi
  vm_reap
  say "VM '$NAME' stopped"
}

# persist_attach CMD...: run CMD in the VM; its stdout, stderr and exit status come back.
persist_attach() {
  local id job rc='' holder t1 t2 gone=0 limit=${VM_TIMEOUT:-0} start=$SECONDS
  [[ "$limit" =~ ^[0-9]+$ ]] || { echo "$PROG: bad VM_TIMEOUT '$limit' (seconds)" >&2; exit 2; }
  vm_load || true
  if ! vm_alive; then
    say "ERROR: VM '$NAME' is not running (stale state of pid ${VPID:-?}; start it again with: $PROG --start$(name_opt))"
    exit 125
  fi
  id="$(date +%s%N)-$$-$RANDOM"
  job="$VMDIR/jobs/$id"
  # Built under a dot name (the agent's glob skips it), then renamed: never seen half-written.
  mkdir "$VMDIR/jobs/.new-$id"
  write_cmd_sh "$VMDIR/jobs/.new-$id/cmd.sh" dumb "$@"
  : >"$VMDIR/jobs/.new-$id/out"; : >"$VMDIR/jobs/.new-$id/err"
  mv "$VMDIR/jobs/.new-$id" "$job"
  vm_ring
  # The tails follow out and err until $holder ends; then they read what is left and exit.
  # $holder ends with this shell too (within 1 s), should it be killed.
  tail -s 1 -f /dev/null --pid=$$ & holder=$!
  tail -q -s 0.05 -c +1 -f --pid="$holder" "$job/out" 2>/dev/null & t1=$!
  tail -q -s 0.05 -c +1 -f --pid="$holder" "$job/err" >&2 2>/dev/null & t2=$!
  # shellcheck disable=SC2329  # invoked by the traps below
  attach_cancel() {
    local k=0
    trap - INT TERM HUP
    : >"$job/cancel"; vm_ring cancel
    while [ ! -s "$job/rc" ] && kill -0 "$VPID" 2>/dev/null && [ $k -lt 50 ]; do sleep 0.1; k=$((k + 1)); done
    kill "$holder" 2>/dev/null || true
    wait "$t1" "$t2" 2>/dev/null || true
    rm -rf "$job"
    exit "$1"
  }
  trap 'attach_cancel 130' INT
  trap 'attach_cancel 143' TERM
  trap 'attach_cancel 129' HUP
  while :; do
    if [ -s "$job/rc" ] && read -r rc <"$job/rc" && [[ "$rc" =~ ^[0-9]+$ ]]; then break; fi
    if ! kill -0 "$VPID" 2>/dev/null; then gone=1; break; fi
    if [ "$limit" -gt 0 ] && [ $((SECONDS - start)) -ge "$limit" ]; then
      say "TIMEOUT: the command did not finish within VM_TIMEOUT=${limit}s; it was stopped (exit 125)"
      attach_cancel 125
    fi
    sleep 0.05
  done
  trap - INT TERM HUP
  kill "$holder" 2>/dev/null || true
  wait "$t1" "$t2" 2>/dev/null || true
  rm -rf "$job"
  if [ "$gone" = 1 ]; then
    say "ERROR: VM '$NAME' stopped while the command ran (exit 125)"
    exit 125
  fi
  exit "$rc"
}
