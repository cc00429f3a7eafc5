#!/usr/bin/env bash
# Session 28 device driver: STEPS="..." BUDGET=seconds bash _dev/s27.sh (calls 2 to 4)
set -u
t0=$(date +%s)
el() { echo $(( $(date +%s) - t0 )); }
[ -d /tmp/wsite/warp ] || bash .wpy/setup.sh
export PYTHONPATH=/tmp/wsite:/tmp/site:$PWD PYTHONUNBUFFERED=1
# The device copy's git history can be stale (session 26): provenance records the real commit.
export MJX_SWARM_GIT_COMMIT=$(cat _dev/REV)
mkdir -p /tmp/runs
LOG=$OUT/log.txt
{ nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv; echo "setup done at $(el) s, code $MJX_SWARM_GIT_COMMIT"; } | tee -a $LOG
cli() { python3 -m mjx_swarm.cli "$@"; }
left() { echo $(( BUDGET - ${RESERVE:-0} - $(el) )); }
pack() { tar -czf $OUT/$1.tgz -C /tmp/runs $1 2>/dev/null; if [ $(stat -c %s $OUT/$1.tgz) -gt 15000000 ]; then (cd $OUT && split -b 15000000 -d $1.tgz $1.tgz.part- && rm $1.tgz); fi; ls -la $OUT/ | tee -a $LOG; }
for s in $STEPS; do
  L=$(left); case $s in bg*) L=99;; esac; [ "$L" -gt 20 ] || { echo "## skip $s (left $L)" | tee -a $LOG; continue; }
  # the A/B's arms must both finish uninterrupted: start the first only with room for both
  [ "$s" = pooloff ] && [ "$L" -lt ${AB_MIN:-320} ] && { echo "## skip pooloff and poolon (left $L)" | tee -a $LOG; SKIPON=1; continue; }
  [ "$s" = poolon ] && [ -n "${SKIPON:-}" ] && continue
  echo "## $s, timeout $L at $(el) s" | tee -a $LOG
  case $s in
    poolon) timeout -s TERM $L python3 -m mjx_swarm.cli sweep sweeps/arena.toml --trials 100 --backend mjx-warp --out /tmp/runs/poolon --quiet 2>&1 | grep -v 'finished \[' | tee -a $LOG; pack poolon;;
    pooloff) MJX_SWARM_POOL_FLOOR=off timeout -s TERM $L python3 -m mjx_swarm.cli sweep sweeps/arena.toml --trials 100 --backend mjx-warp --out /tmp/runs/pooloff --quiet 2>&1 | grep -v 'finished \[' | tee -a $LOG; pack pooloff;;
    faults_warp|noise_warp) f=${s%_warp}; timeout -s TERM $L python3 -m mjx_swarm.cli sweep sweeps/$f.toml --trials ${NT:-250} --backend mjx-warp --out /tmp/runs/$s --quiet 2>&1 | grep -v 'finished \[' | tee -a $LOG; pack $s;;
    bgpeek) tail -5 /tmp/bg.log | tee -a $LOG; echo "scalability parts $(ls /tmp/runs/scalability/parts 2>/dev/null | wc -l)" | tee -a $LOG;;
    bgstop) pkill -TERM -f '^python3 -m mjx_swarm.cli sweep sweeps/scalability.toml' ; for i in $(seq 1 90); do pgrep -f 'mjx_swarm.cli sweep sweeps/scalability.toml' >/dev/null || break; sleep 1; done; sleep 2; cat /tmp/bg.log | tee -a $LOG; pack scalability;;
    *) echo "unknown step $s" | tee -a $LOG;;
  esac
  echo "rc ${PIPESTATUS[0]} at $(el) s" | tee -a $LOG
done
echo "done $(el) s" | tee -a $LOG
