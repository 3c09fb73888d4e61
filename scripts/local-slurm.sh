#!/usr/bin/env bash
# A real one-node Slurm cluster on this host, for efflow sweep --backend slurm and its test:
# munged, slurmctld and slurmd from Debian's munge and slurm-wlm, started by hand (root, no
# systemd), with a generated /etc/slurm/slurm.conf (no cgroups, no accounting).
#   bash scripts/local-slurm.sh up      start it (installs the packages if missing); waits for
#                                       the node to be idle
#   bash scripts/local-slurm.sh down    stop the daemons
#   bash scripts/local-slurm.sh status  sinfo
# A slurm.conf that this script did not write is left alone (the script refuses to run).
set -euo pipefail

conf=/etc/slurm/slurm.conf
state=/var/spool/efflow-slurm
logs=/var/log/efflow-slurm
run=/run/efflow-slurm
marker="# written by efflow scripts/local-slurm.sh"

if [[ "$(id -u)" != 0 ]]; then
  echo "local-slurm.sh: run as root (the daemons run as root here)" >&2
  exit 2
fi

install_packages() {
  if ! command -v slurmctld > /dev/null || ! command -v munged > /dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends slurm-wlm slurm-client munge
  fi
}

write_conf() {
  if [[ -f "$conf" ]] && ! grep -q "^$marker" "$conf"; then
    echo "local-slurm.sh: $conf exists and is not ours; not touching it" >&2
    exit 2
  fi
  local node cpus memory
  node=$(hostname -s)
  cpus=$(nproc)
  memory=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 1024 ))
  mkdir -p /etc/slurm "$state/ctld" "$state/d" "$logs" "$run"
  cat > "$conf" <<EOF
$marker
ClusterName=efflow
SlurmctldHost=$node(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$state/ctld
SlurmdSpoolDir=$state/d
SlurmctldPidFile=$run/slurmctld.pid
SlurmdPidFile=$run/slurmd.pid
SlurmctldLogFile=$logs/slurmctld.log
SlurmdLogFile=$logs/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
KillWait=30
# A requeued job waits cred_expire seconds before it may start again (default 120; started
# sooner, its launch fails on the revoked credential and the job ends with exit 1).
AuthInfo=cred_expire=30
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$memory State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
}

start_munge() {
  if pgrep -x munged > /dev/null; then return; fi
  mkdir -p /run/munge /var/lib/munge /var/log/munge /etc/munge
  if [[ ! -s /etc/munge/munge.key ]]; then
    dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
  fi
  chown -R munge:munge /run/munge /var/lib/munge /var/log/munge /etc/munge
  chmod 0700 /etc/munge /var/lib/munge /var/log/munge
  chmod 0400 /etc/munge/munge.key
  chmod 0755 /run/munge
  runuser -u munge -- /usr/sbin/munged
  # `down` stops munged only when `up` started it (a munged that was running before, e.g. a
  # site's own, is left alone).
  touch "$run/munged.started"
}

up() {
  install_packages
  write_conf
  start_munge
  pgrep -x slurmctld > /dev/null || slurmctld
  pgrep -x slurmd > /dev/null || slurmd
  for _ in $(seq 1 60); do
    if sinfo -h -o '%T' 2> /dev/null | grep -qE '^(idle|mixed|allocated)'; then
      sinfo
      return
    fi
    sleep 1
  done
  echo "local-slurm.sh: the node did not become idle; see $logs/" >&2
  sinfo || true
  tail -n 20 "$logs/slurmctld.log" "$logs/slurmd.log" >&2 || true
  exit 1
}

down() {
  local daemons=(slurmd slurmctld)
  [[ -e "$run/munged.started" ]] && daemons+=(munged)
  for daemon in "${daemons[@]}"; do
    pkill -x "$daemon" 2> /dev/null || true
  done
  for _ in $(seq 1 20); do
    local running=0
    for daemon in "${daemons[@]}"; do
      pgrep -x "$daemon" > /dev/null && running=1
    done
    [[ $running == 0 ]] && break
    sleep 0.5
  done
  rm -f "$run/munged.started"
}

case "${1:-}" in
  up) up ;;
  down) down ;;
  status) sinfo ;;
  *) echo "usage: local-slurm.sh up|down|status" >&2; exit 2 ;;
esac
