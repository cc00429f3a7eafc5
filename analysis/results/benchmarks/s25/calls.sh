#!/usr/bin/env bash
# Session 25 device driver: STEPS="..." BUDGET=seconds bash _dev/s25.sh (calls 2 to 4)
set -u
t0=$(date +%s)
el() { echo $(( $(date +%s) - t0 )); }
[ -d /tmp/wsite/warp ] || bash .wpy/setup.sh
export PYTHONPATH=/tmp/wsite:/tmp/site:$PWD PYTHONUNBUFFERED=1
mkdir -p /tmp/runs
LOG=$OUT/log.txt
{ nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv; echo "setup done at $(el) s, code $(git rev-parse --short HEAD 2>/dev/null || cat _dev/REV)"; } | tee -a $LOG
cli() { python3 -m mjx_swarm.cli "$@"; }
left() { echo $(( BUDGET - ${RESERVE:-0} - $(el) )); }
pack() { tar -czf $OUT/$1.tgz -C /tmp/runs $1 2>/dev/null; if [ $(stat -c %s $OUT/$1.tgz) -gt 15000000 ]; then (cd $OUT && split -b 15000000 -d $1.tgz $1.tgz.part- && rm $1.tgz); fi; ls -la $OUT/ | tee -a $LOG; }
for s in $STEPS; do
  L=$(left); case $s in bg*) L=99;; esac; [ "$L" -gt 20 ] || { echo "## skip $s (left $L)" | tee -a $LOG; continue; }
  echo "## $s, timeout $L at $(el) s" | tee -a $LOG
  case $s in
    bench_mixed) timeout -s INT $L python3 -m mjx_swarm.cli bench --robots 20 --batch 1024,2048,16384 --steps 10 --engines mjx-warp --mixed --no-baseline --out /tmp/runs/bench_mixed 2>&1 | tee -a $LOG; pack bench_mixed;;
    bench_full) timeout -s INT $L python3 -m mjx_swarm.cli bench --robots 5,20,100 --batch 4096,16384 --steps 5 --engines mjx-warp --solver newton,cg:30 --out /tmp/runs/bench_full 2>&1 | tee -a $LOG; pack bench_full;;
    kernels) timeout -s INT $L python3 -m mjx_swarm.cli bench --robots 5,20,100 --batch 1024 --steps 2 --no-baseline --engines mjx-warp --kernels --solver newton,cg:30 --out /tmp/runs/kernels 2>&1 | tee -a $LOG; pack kernels;;
    density) [ -d /tmp/runs/density ] || tar -xzf _dev/density_in_progress.tgz -C /tmp/runs
      timeout -s INT $L python3 -m mjx_swarm.cli sweep sweeps/density.toml --backend mjx-warp --out /tmp/runs/density --quiet 2>&1 | grep -v '^density: .*finished \[' | tee -a $LOG; pack density;;
    size) [ -d /tmp/runs/size ] || tar -xzf _dev/size_in_progress.tgz -C /tmp/runs
      timeout -s INT $L python3 -m mjx_swarm.cli sweep sweeps/size.toml --backend mjx-warp --out /tmp/runs/size --quiet 2>&1 | tee -a $LOG; pack size;;
    shape) timeout -s INT $L python3 -m mjx_swarm.cli sweep sweeps/shape.toml --backend mjx-warp --out /tmp/runs/shape --quiet 2>&1 | grep -v 'finished \[' | tee -a $LOG; pack shape;;
    cbase) timeout -s INT $L python3 -m mjx_swarm.cli bench --robots 20 --batch 16384 --steps 5 --engines mjx-warp --cpu-batch 256 --out /tmp/runs/cbase 2>&1 | tee -a $LOG; pack cbase;;
    table1) timeout -s INT $L python3 -m mjx_swarm.cli sweep sweeps/$s.toml --backend mjx-warp --out /tmp/runs/$s --quiet 2>&1 | tee -a $LOG; pack $s;;
    abon) timeout -s INT $L python3 -m mjx_swarm.cli sweep sweeps/table1.toml --points 0,1 --trials 250 --backend mjx-warp --out /tmp/runs/abon --quiet 2>&1 | tee -a $LOG; pack abon;;
    aboff) MJX_SWARM_MERGE_CONTROLLERS=off timeout -s INT $L python3 -m mjx_swarm.cli sweep sweeps/table1.toml --points 0,1 --trials 250 --backend mjx-warp --out /tmp/runs/aboff --quiet 2>&1 | tee -a $LOG; pack aboff;;
    robots_cg) [ -d /tmp/runs/robots_cg ] || tar -xzf _dev/robots_cg_in_progress.tgz -C /tmp/runs
      timeout -s INT $L python3 -m mjx_swarm.cli sweep sweeps/robots_cg.toml --backend mjx-warp --out /tmp/runs/robots_cg --quiet 2>&1 | grep -v 'finished \[' | tee -a $LOG; pack robots_cg;;
    bgpeek) tail -5 /tmp/bg.log | tee -a $LOG; for d in noise60 faults100; do echo "$d parts $(ls /tmp/runs/$d/parts 2>/dev/null | wc -l)"; done | tee -a $LOG; (cd /tmp/runs && tar -czf $OUT/bg_snap.tgz --exclude='*.tmp*' --exclude='trajectories.parquet' noise60 faults100 2>/dev/null); ls -la $OUT/bg_snap.tgz | tee -a $LOG;;
    bgstop) pkill -INT -f '^python3 -m mjx_swarm.cli sweep sweeps/(noise|faults).toml' ; for i in $(seq 1 60); do pgrep -f 'mjx_swarm.cli sweep sweeps/(noise|faults).toml' >/dev/null || break; sleep 1; done; sleep 2; cat /tmp/bg.log | tee -a $LOG; pack noise60; pack faults100;;
    *) timeout -s INT $L python3 -m mjx_swarm.cli sweep sweeps/$s.toml --backend mjx-warp --out /tmp/runs/$s --quiet 2>&1 | grep -v 'finished \[' | tee -a $LOG; pack $s;;
  esac
  echo "rc ${PIPESTATUS[0]} at $(el) s" | tee -a $LOG
done
echo "done $(el) s" | tee -a $LOG
