#!/usr/bin/env bash
# A single-node SLURM cluster on this machine, for the campaign tests and for trying
# `hfta campaign run --slurm` without a cluster: munged, slurmctld and slurmd, all state under
# DIR, no cgroups, no accounting database (so `sacct` has nothing; `squeue` works).
#   scripts/slurm-local.sh start DIR   # writes DIR/slurm.conf, starts the daemons, waits for the node
#   scripts/slurm-local.sh stop DIR    # stops the daemons it started
# Clients find the cluster through SLURM_CONF=DIR/slurm.conf. Needs root and
# `scripts/setup-system.sh --slurm` (Debian's slurm-wlm and munge).
set -euo pipefail
cmd=${1:?usage: slurm-local.sh start|stop DIR}
dir=$(realpath -m "${2:?usage: slurm-local.sh start|stop DIR}")
conf="$dir/slurm.conf"

stop_pidfile() {
  local f=$1
  if [[ -f $f ]]; then
    local pid
    pid=$(cat "$f")
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
    rm -f "$f"
  fi
}

case "$cmd" in
start)
  command -v slurmctld >/dev/null || { echo "slurm-local: no slurmctld (run scripts/setup-system.sh --slurm)" >&2; exit 3; }
  mkdir -p "$dir"/{state,spool,log,run,munge}
  host=$(hostname -s)
  node=$(slurmd -C | head -1 | sed 's/ UpTime=.*//')
  cat > "$conf" <<CONF
ClusterName=hfta-local
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/run/slurmctld.pid
SlurmdPidFile=$dir/run/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
KillWait=5
$node State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
  # munge: its own socket under DIR, so a system munged (if any) is left alone.
  if [[ ! -S $dir/munge/munge.socket ]] || ! munge -n -S "$dir/munge/munge.socket" >/dev/null 2>&1; then
    key=/etc/munge/munge.key
    [[ -f $key ]] || { echo "slurm-local: no $key (munge not installed?)" >&2; exit 3; }
    chown -R munge:munge "$dir/munge"
    runuser -u munge -- munged --socket="$dir/munge/munge.socket" --pid-file="$dir/munge/munged.pid" \
      --log-file="$dir/munge/munged.log" --seed-file="$dir/munge/munged.seed" --key-file="$key" --force
  fi
  # slurmctld and slurmd talk to munge through the socket named in their environment.
  export SLURM_CONF="$conf"
  # AuthInfo names the socket for the daemons and the clients alike.
  sed -i "s|^AuthType=auth/munge|AuthType=auth/munge\nAuthInfo=socket=$dir/munge/munge.socket|" "$conf"
  slurmctld -f "$conf"
  slurmd -f "$conf"
  for _ in $(seq 100); do
    if sinfo -h -o '%t' 2>/dev/null | grep -qE '^(idle|mix|alloc)'; then
      echo "slurm-local: up ($conf)"
      exit 0
    fi
    sleep 0.2
  done
  echo "slurm-local: the node did not come up; see $dir/log" >&2
  exit 4
  ;;
stop)
  export SLURM_CONF="$conf"
  stop_pidfile "$dir/run/slurmd.pid"
  stop_pidfile "$dir/run/slurmctld.pid"
  stop_pidfile "$dir/munge/munged.pid"
  echo "slurm-local: stopped"
  ;;
*)
  echo "slurm-local: expected start or stop, got $cmd" >&2
  exit 2
  ;;
esac
