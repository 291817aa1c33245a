#!/usr/bin/env bash
# Tears down the cluster .ci/slurm/start.sh started: cancels every job, stops slurmd,
# slurmctld and munged (each by the pid file it wrote), removes its state.
set -uo pipefail
state="${SLURM_CI_DIR:-/tmp/birdseye-slurm}"
command -v scancel >/dev/null && timeout 10 scancel --full --quiet --user=root 2>/dev/null
stop_pid_file() {
  local file="$1"
  [ -s "$file" ] || return 0
  local pid
  pid="$(cat "$file")"
  if kill -0 "$pid" 2>/dev/null; then
    kill "$pid" 2>/dev/null
    for _ in $(seq 200); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -0 "$pid" 2>/dev/null && kill -9 "$pid" 2>/dev/null
  fi
  rm -f "$file"
}
stop_pid_file "$state/slurmd.pid"
stop_pid_file "$state/slurmctld.pid"
stop_pid_file /run/munge/munged.pid
rm -rf "$state"
exit 0
