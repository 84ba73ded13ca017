#!/usr/bin/env bash
# One prepared GPU lease for the learner issue: benchmarks (the previous learner as baseline, then this one),
# then the training queue (RUNS/queue.tsv), each finished run evaluated (300 episodes) with its learning curve.
# Run from the code root on the GPU machine with PYTHONPATH=~/wq-site:$PWD; BASE (optional) is the root of
# the baseline code; RESTORE_FROM (optional) names earlier leases' results trees to go on from (gpu_queue.py
# restore). Everything lands under RUNS; `python3 tools/gpu_queue.py collect OUT` packs it.
set -u
export RUNS=${RUNS:-runs/gpu_session} DEVICE=${DEVICE:-cuda:0} NUM_ENVS=${NUM_ENVS:-8192} SAVE_INTERVAL=${SAVE_INTERVAL:-15}
export EVAL_EPISODES=${EVAL_EPISODES:-300} EVAL_PARALLEL=${EVAL_PARALLEL:-2} CURVE_EVERY=${CURVE_EVERY:-2} PYTHONUNBUFFERED=1
B=$RUNS/bench; mkdir -p "$B"
stamp() { echo "[$(date +%H:%M:%S)] $*"; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > "$B/gpu.txt" 2>&1
stamp "gpu: $(tail -1 "$B/gpu.txt")"
# the campaign's queue (tools/gpu_queue.py default_plan: ours on the four tasks, the baselines, the failure tasks,
# second seeds, the studies), each run with its budget (BUDGET_WALK43 / BUDGET_WALK21, or SAMPLES for all)
python3 tools/gpu_queue.py plan || exit 2
if [ -n "${RESTORE_FROM:-}" ]; then  # earlier leases' committed results trees, oldest first: done runs stay done
  stamp "restore from $RESTORE_FROM"; python3 tools/gpu_queue.py restore $RESTORE_FROM
fi
if [ -n "${BASE:-}" ] && [ ! -f "$B/train_base_4096.json" ]; then
  stamp "baseline learner: bench train 4096 ours"
  PYTHONPATH="$HOME/wq-site:$BASE" python3 -m warp_quad.bench train --device "$DEVICE" --num-envs 4096 --methods ours \
    --iterations 3 --out "$B/train_base_4096.json"
fi
# SKIP_BENCHMARKS=1: straight to the queue (a second machine in one session, the benchmarks already brought back)
if [ "${SKIP_BENCHMARKS:-0}" != 1 ]; then
SIZES=${TRAIN_SIZES:-4096,16384}
[ -f "$B/train.json" ] || { stamp "bench train $SIZES"; python3 -m warp_quad.bench train --device "$DEVICE" --num-envs "$SIZES" --methods "${BENCH_METHODS:-ours,mappo,ppo}" --iterations 3 --out "$B/train.json"; }
# the learner at a larger world count, one method (TRAIN_LARGE_SIZES="" skips it)
LARGE=${TRAIN_LARGE_SIZES-16384}
if [ -n "$LARGE" ] && [ ! -f "$B/train_large.json" ]; then
  stamp "bench train $LARGE ${TRAIN_LARGE_METHODS:-ours}"
  python3 -m warp_quad.bench train --device "$DEVICE" --num-envs "$LARGE" --methods "${TRAIN_LARGE_METHODS:-ours}" --iterations 3 --out "$B/train_large.json"
fi
ENV=${ENV_SIZES-$SIZES,$LARGE}; ENV=${ENV%,}  # ENV_SIZES="" skips bench env
[ -z "$ENV" ] || [ -f "$B/env.json" ] || { stamp "bench env $ENV"; python3 -m warp_quad.bench env --device "$DEVICE" --num-envs "$ENV" --steps 100 --out "$B/env.json"; }
if [ "${PROFILE:-0}" = 1 ] && [ ! -f "$B/profile_4096.json" ]; then
  stamp "bench profile 4096"; python3 -m warp_quad.bench profile --device "$DEVICE" --num-envs 4096 --steps 30 --out "$B/profile_4096.json"
fi
# the learner's options at SWEEP_ENVS worlds (the queue's by default), one bench each (LEARNER_SWEEP: ';'-separated
# override sets; "" skips it): the eager update, precisions and mini-batch counts against the defaults (docs/PERFORMANCE.md)
SWEEP_ENVS=${SWEEP_ENVS:-$NUM_ENVS}
IFS=';' read -ra sweep <<< "${LEARNER_SWEEP-learner.graph_update=false;learner.precision=bf16;learner.precision=fp32;learner.num_mini_batches=2}"
for i in "${!sweep[@]}"; do
  [ -n "${sweep[$i]// }" ] && [ ! -f "$B/train_sweep_$i.json" ] || continue
  stamp "bench train $SWEEP_ENVS ours ${sweep[$i]}"
  python3 -m warp_quad.bench train --device "$DEVICE" --num-envs "$SWEEP_ENVS" --methods ours --iterations 3 --out "$B/train_sweep_$i.json" ${sweep[$i]}
done
if [ -n "${LEARNER_SWEEP-x}" ] && [ ! -f "$B/train_sweep_base.json" ]; then  # the defaults at the same size
  if [ "$SWEEP_ENVS" = "$SIZES" ] && [ -f "$B/train.json" ]; then
    cp "$B/train.json" "$B/train_sweep_base.json"  # bench train above measured exactly that
  else
    stamp "bench train $SWEEP_ENVS ours (defaults)"
    python3 -m warp_quad.bench train --device "$DEVICE" --num-envs "$SWEEP_ENVS" --methods ours --iterations 3 --out "$B/train_sweep_base.json"
  fi
fi
fi
touch "$RUNS/benchmarks.done"  # the CUDA tests and MPC probes of tools/gpu_lease.sh wait for it (made even if one failed)
stamp "warp kernel cache after the benchmarks: $(du -sh ~/.cache/warp 2>/dev/null | cut -f1)"
stamp "queue: $(grep -vc '^#' "$RUNS/queue.tsv") runs at $NUM_ENVS worlds (budgets in queue.tsv)"
python3 tools/gpu_queue.py worker
stamp "queue done"
