#!/usr/bin/env bash
# Background C-engine study on the device host's CPU cores, beside the GPU sweeps.
# setsid'd from call 1; runs until BGT seconds in all, then checkpoints (SIGINT) and exits.
# sweeps/polygons.toml from the committed 20 per polygon (adopted from the table, no parts/),
# to 40, then 60, 80 and 100 per polygon while time is left (--force: a trial's seed does not
# depend on the count).
REPO=$PWD
export MJX_SWARM_GIT_COMMIT=$(cat $REPO/_dev/REV)
mkdir -p /tmp/runs
[ -d /tmp/runs/polygons ] || { tar -xzf $REPO/_dev/polygons_data.tgz -C /tmp/runs && mv /tmp/runs/data /tmp/runs/polygons; }
rm -rf /tmp/bgrepo && mkdir -p /tmp/bgrepo && cp -r mjx_swarm sweeps pyproject.toml /tmp/bgrepo/ && cd /tmp/bgrepo
export PYTHONPATH=/tmp/site:/tmp/bgrepo PYTHONUNBUFFERED=1 JAX_PLATFORMS=cpu
t0=$(date +%s)
echo "bg start $t0 nproc $(nproc) commit $MJX_SWARM_GIT_COMMIT"
for T in 40 60 80 100; do
  L=$(( ${BGT:-1700} - $(date +%s) + t0 ))
  [ $L -gt 30 ] || break
  echo "bg polygons --trials $T, timeout $L s at $(( $(date +%s) - t0 )) s"
  nice -n 10 timeout -s INT $L python3 -m mjx_swarm.cli sweep sweeps/polygons.toml --trials $T --force --backend mujoco --out /tmp/runs/polygons --quiet 2>&1 | grep -v 'finished \['
  rc=${PIPESTATUS[0]}
  echo "bg polygons $T rc $rc end $(( $(date +%s) - t0 )) s"
  [ $rc -eq 0 ] || break
done
