#!/usr/bin/env bash
# Background C-engine studies on the device host's CPU cores, beside the GPU sweep.
# setsid'd from call 1; runs until BGT seconds in all, then checkpoints (SIGINT) and exits.
# 1. noise.toml --trials 60, continued from s24/noise60_in_progress.tgz;
# 2. faults.toml --trials 100 --force, continued from the finished 60 per point (parts/).
REPO=$PWD
export MJX_SWARM_GIT_COMMIT=$(git rev-parse HEAD 2>/dev/null || cat _dev/REV)
mkdir -p /tmp/runs
[ -d /tmp/runs/noise60 ] || tar -xzf $REPO/_dev/noise60_in_progress.tgz -C /tmp/runs
[ -d /tmp/runs/faults100 ] || { tar -xzf $REPO/_dev/faults60_parts.tgz -C /tmp/runs && mv /tmp/runs/faults60 /tmp/runs/faults100; }
rm -rf /tmp/bgrepo && mkdir -p /tmp/bgrepo && cp -r mjx_swarm sweeps pyproject.toml /tmp/bgrepo/ && cd /tmp/bgrepo
export PYTHONPATH=/tmp/site:/tmp/bgrepo PYTHONUNBUFFERED=1 JAX_PLATFORMS=cpu
t0=$(date +%s)
echo "bg start $t0 nproc $(nproc) noise60 parts $(ls /tmp/runs/noise60/parts | wc -l) faults100 parts $(ls /tmp/runs/faults100/parts | wc -l)"
nice -n 10 timeout -s INT ${BGT:-1700} python3 -m mjx_swarm.cli sweep sweeps/noise.toml --trials 60 --backend mujoco --out /tmp/runs/noise60 --quiet 2>&1 | grep -v 'finished \['
echo "bg noise rc ${PIPESTATUS[0]} end $(date +%s)"
L=$(( ${BGT:-1700} - $(date +%s) + t0 ))
[ -f /tmp/runs/noise60/trials.parquet ] && [ $L -gt 30 ] && nice -n 10 timeout -s INT $L python3 -m mjx_swarm.cli sweep sweeps/faults.toml --trials 100 --force --backend mujoco --out /tmp/runs/faults100 --quiet 2>&1 | grep -v 'finished \['
echo "bg faults rc ${PIPESTATUS[0]} end $(date +%s)"
