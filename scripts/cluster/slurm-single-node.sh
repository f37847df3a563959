#!/usr/bin/env bash
# Sets up and starts a single-node Slurm cluster on this machine from Debian's packages
# (slurmctld, slurmd, slurm-client, munge), for the test of deploy/slurm/ (tests/tests/slurm.rs).
# Idempotent: installs what is missing, (re)writes the configuration it owns, starts the
# daemons that are not running, and waits until the node takes jobs. Needs root (or sudo).
# Leaves an existing /etc/slurm/slurm.conf that it did not write alone.
#   bash scripts/cluster/slurm-single-node.sh        # exit 0: `sbatch` works here
set -euo pipefail

sudo=""
if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
marker="# written by pendulum-hil scripts/cluster/slurm-single-node.sh"
conf=/etc/slurm/slurm.conf

if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
   || ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
  echo "slurm-single-node: installing slurmctld slurmd slurm-client munge"
  $sudo apt-get update -qq
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
    slurmctld slurmd slurm-client munge >/dev/null
fi

host=$(hostname -s)
cpus=$(nproc)
if [ ! -f "$conf" ] || grep -qF "$marker" "$conf"; then
  $sudo mkdir -p /etc/slurm /var/spool/pendulum-slurm/ctld /var/spool/pendulum-slurm/d /var/log/slurm
  $sudo tee "$conf" >/dev/null <<CONF
$marker
ClusterName=pendulum
SlurmctldHost=$host
AuthType=auth/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=/var/spool/pendulum-slurm/ctld
SlurmdSpoolDir=/var/spool/pendulum-slurm/d
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
# No cgroups: this also runs inside containers and sandboxes.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
fi

# munge: a key, its run directory, the daemon.
if [ ! -s /etc/munge/munge.key ]; then
  $sudo mkdir -p /etc/munge
  $sudo dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 status=none
  $sudo chown munge:munge /etc/munge/munge.key
  $sudo chmod 400 /etc/munge/munge.key
fi
$sudo mkdir -p /run/munge
$sudo chown munge:munge /run/munge
if ! munge -n >/dev/null 2>&1; then
  $sudo runuser -u munge -- /usr/sbin/munged
fi
for _ in $(seq 50); do munge -n >/dev/null 2>&1 && break; sleep 0.1; done
munge -n | unmunge >/dev/null

fail() {
  echo "slurm-single-node: $1; see /var/log/slurm/" >&2
  exit 1
}
pgrep -x slurmctld >/dev/null || $sudo slurmctld || fail "slurmctld did not start"
for _ in $(seq 100); do scontrol ping >/dev/null 2>&1 && break; sleep 0.2; done
pgrep -x slurmd >/dev/null || $sudo slurmd || fail "slurmd did not start"
# A node left DOWN or DRAINED by an earlier run is put back.
$sudo scontrol update nodename="$host" state=resume >/dev/null 2>&1 || true
for _ in $(seq 150); do
  state=$(sinfo -h -n "$host" -o %T 2>/dev/null | head -1)
  case "$state" in
    idle*|mixed*|allocated*) echo "slurm-single-node: $host is $state ($cpus CPUs)"; exit 0 ;;
  esac
  sleep 0.2
done
fail "$host did not come up (state: ${state:-unknown})"
