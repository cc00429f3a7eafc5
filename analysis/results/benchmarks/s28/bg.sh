#!/usr/bin/env bash
# Background C-engine study on the device host's CPU cores, beside the GPU sweeps.
# setsid'd from call 1; runs until BGT seconds in all, then checkpoints (SIGTERM: a job started with & ignores SIGINT) and exits.
# sweeps/scalability.toml from the committed 5 trials per point at 27 of its 30 points
# (adopted from the table, no parts/): first chen2015's three 200-robot points at 5 (points
# 19, 24, 29), then 10 per point at every point while time is left (--force: a trial's seed does
# not depend on the count).
REPO=$PWD
export MJX_SWARM_GIT_COMMIT=$(cat $REPO/_dev/REV)
mkdir -p /tmp/runs
[ -d /tmp/runs/scalability ] || { tar -xzf $REPO/_dev/scalability_data.tgz -C /tmp/runs && mv /tmp/runs/data /tmp/runs/scalability; }
rm -rf /tmp/bgrepo && mkdir -p /tmp/bgrepo && cp -r mjx_swarm sweeps pyproject.toml /tmp/bgrepo/ && cd /tmp/bgrepo
export PYTHONPATH=/tmp/site:/tmp/bgrepo PYTHONUNBUFFERED=1 JAX_PLATFORMS=cpu
t0=$(date +%s)
echo "bg start $t0 nproc $(nproc) commit $MJX_SWARM_GIT_COMMIT"
for A in "--trials 5 --points 19,24,29 --force" "--trials 10 --force"; do
  L=$(( ${BGT:-1700} - $(date +%s) + t0 ))
  [ $L -gt 30 ] || break
  echo "bg scalability $A, timeout $L s at $(( $(date +%s) - t0 )) s"
  nice -n 10 timeout -s TERM $L python3 -m mjx_swarm.cli sweep sweeps/scalability.toml $A --backend mujoco --out /tmp/runs/scalability --quiet 2>&1 | grep -v 'finished \['
  rc=${PIPESTATUS[0]}
  echo "bg scalability rc $rc end $(( $(date +%s) - t0 )) s"
  [ $rc -eq 0 ] || break
done
