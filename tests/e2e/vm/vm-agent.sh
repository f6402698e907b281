#!/bin/bash
# vm-agent.sh STATE -- the command agent of a persistent VM (tests/e2e/vm/run --start).
# Runs inside the guest, chrooted, as a child of uml-init.sh (vm.mode=agent); the runner copies
# it to STATE/agent. STATE (in WORKDIR, shared with the host through hostfs) holds:
#   jobs/ID/cmd.sh    a job, put there by `run --attach` (renamed in whole, so never half-written)
#   jobs/ID/out, err  the job's stdout and stderr (hostfs writes go through to the host at once)
#   jobs/ID/rc        its exit status, written when the command has exited
#   jobs/ID/cancel    written by the host when the attach is interrupted: the job gets SIGTERM
#   halt              written by `run --stop`: stop every process, then the VM powers off
#   ready             written here once the agent listens (vcan is up by then)
# The host rings a doorbell after each change: a line on console line 1 (/dev/tty1, fed from
# the FIFO STATE/bell), so the agent sleeps in `read` instead of polling; it also looks every 2 s.
# Names are only ever learnt by readdir (globs): the guest's dcache may keep negative entries
# of hostfs names it looked up before the host created them.
ST=$1
shopt -s nullglob
exec 3<>/dev/tty1 || { echo "VM-AGENT-FAIL: cannot open /dev/tty1 (the doorbell)"; exit 1; }
declare -A running=()   # job id -> guest pid of its command (process group leader)

run_job() {   # $1 = job dir; runs in a subshell of the agent
  local j=$1 pid rc
  # setsid: the job is a process group of its own (so cancel reaches its children) and has
  # no controlling tty; it is not a group leader here, so setsid execs without forking.
  setsid /bin/sh "$j/cmd.sh" </dev/null >"$j/out" 2>"$j/err" &
  pid=$!
  echo "$pid" >"$j/pid"
  wait "$pid"
  rc=$?
  echo "$rc" >"$j/rc"
}

others_left() {   # a user process other than init and this agent? (kernel threads: empty cmdline)
  local p a
  for p in /proc/[0-9]*; do
    p=${p#/proc/}
    if [ "$p" = 1 ] || [ "$p" = "$BASHPID" ]; then continue; fi
    IFS= read -r -d '' a <"/proc/$p/cmdline" 2>/dev/null && return 0
  done
  return 1
}

halt_all() {
  echo "VM-AGENT halt requested"
  local i
  kill -TERM -1 2>/dev/null   # every process but this one and init
  # Up to 1 s for them to exit; read -t: a sleep without an exec.
  for i in 1 2 3 4 5 6 7 8 9 10; do
    others_left || break
    read -r -t 0.1 -u 3 _
  done
  kill -KILL -1 2>/dev/null
  exit 0
}

echo "$BASHPID" >"$ST/ready"
while :; do
  h=("$ST"/hal[t]); [ ${#h[@]} -gt 0 ] && halt_all
  declare -A seen=()
  for j in "$ST"/jobs/*; do
    id=${j##*/}
    seen[$id]=1
    if [ -z "${running[$id]:-}" ]; then
      running[$id]=started
      run_job "$j" &
    else
      c=("$j"/cance[l])
      if [ ${#c[@]} -gt 0 ] && [ "${running[$id]}" = started ]; then
        read -r pid <"$j/pid" && kill -TERM -- "-$pid" 2>/dev/null
        running[$id]=cancelled
      fi
    fi
  done
  for id in "${!running[@]}"; do [ -n "${seen[$id]:-}" ] || unset "running[$id]"; done
  unset seen
  read -r -t 2 -u 3 _ || { [ $? -gt 128 ] || sleep 1; }   # >128: timeout; else no busy loop
done
