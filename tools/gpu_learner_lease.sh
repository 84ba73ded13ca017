#!/usr/bin/env bash
# One prepared GPU lease for the learner issue: benchmarks (the previous learner as baseline, then this one),
# then the training queue (RUNS/queue.tsv), each finished run evaluated (300 episodes) with its learning curve.
# Run from the code root on the GPU machine with PYTHONPATH=~/wq-site:$PWD; BASE (optional) is the root of
# the baseline code. Everything lands under RUNS; `python3 tools/gpu_queue.py collect OUT` packs it.
set -u
export RUNS=${RUNS:-runs/gpu_session} DEVICE=${DEVICE:-cuda:0} NUM_ENVS=${NUM_ENVS:-8192} SAMPLES=${SAMPLES:-30e6}
export EVAL_EPISODES=${EVAL_EPISODES:-300} EVAL_PARALLEL=${EVAL_PARALLEL:-2} CURVE_EVERY=${CURVE_EVERY:-2} PYTHONUNBUFFERED=1
B=$RUNS/bench; mkdir -p "$B"
stamp() { echo "[$(date +%H:%M:%S)] $*"; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > "$B/gpu.txt" 2>&1
stamp "gpu: $(tail -1 "$B/gpu.txt")"
if [ -n "${BASE:-}" ] && [ ! -f "$B/train_base_4096.json" ]; then
  stamp "baseline learner: bench train 4096 ours"
  PYTHONPATH="$HOME/wq-site:$BASE" python3 -m warp_quad.bench train --device "$DEVICE" --num-envs 4096 --methods ours \
    --iterations 3 --out "$B/train_base_4096.json"
fi
SIZES=${TRAIN_SIZES:-4096,16384}
[ -f "$B/train.json" ] || { stamp "bench train $SIZES"; python3 -m warp_quad.bench train --device "$DEVICE" --num-envs "$SIZES" --methods "${BENCH_METHODS:-ours,mappo,ppo}" --iterations 3 --out "$B/train.json"; }
[ -f "$B/env.json" ] || { stamp "bench env $SIZES"; python3 -m warp_quad.bench env --device "$DEVICE" --num-envs "$SIZES" --steps 100 --out "$B/env.json"; }
if [ "${PROFILE:-0}" = 1 ] && [ ! -f "$B/profile_4096.json" ]; then
  stamp "bench profile 4096"; python3 -m warp_quad.bench profile --device "$DEVICE" --num-envs 4096 --steps 30 --out "$B/profile_4096.json"
fi
if [ ! -f "$RUNS/queue.tsv" ]; then
  save="learner.save_interval=${SAVE_INTERVAL:-15}"
  gauss="learner.distribution=gaussian learner.std_mode=bounded"
  {
    printf '# name\tgroup\ttask\tmethod\tseed\toverrides\n'
    printf 'walk4_ours_seed0\ttable1\twalk4\tours\t0\t%s\n' "$save"
    printf 'walk3_ours_seed0\ttable1\twalk3\tours\t0\t%s\n' "$save"
    printf 'walk4_ours-gaussian_seed0\tstd\twalk4\tours\t0\t%s %s\n' "$save" "$gauss"
    for t in fail1-lift fail1-limp; do printf '%s_ours_seed0\tfailure\t%s\tours\t0\t%s\n' $t $t "$save"; done
    for t in walk4 walk3; do for m in mappo ppo; do printf '%s_%s_seed0\ttable1\t%s\t%s\t0\t%s\n' $t $m $t $m "$save"; done; done
    printf 'walk4_ours-gaussfree0_seed0\tstd\twalk4\tours\t0\t%s %s\n' "$save" "learner.distribution=gaussian learner.std_mode=free learner.entropy_coef_continuous=0"
    printf 'walk2_ours_seed0\ttable1\twalk2\tours\t0\t%s\n' "$save"
    printf 'walk1_ours_seed0\ttable1\twalk1\tours\t0\t%s\n' "$save"
    for t in fail1-lift fail1-limp; do for m in mappo ppo; do printf '%s_%s_seed0\tfailure\t%s\t%s\t0\t%s\n' $t $m $t $m "$save"; done; done
    printf 'walk3_ours-gaussian_seed0\tstd\twalk3\tours\t0\t%s %s\n' "$save" "$gauss"
  } > "$RUNS/queue.tsv"
fi
stamp "queue: $(grep -vc '^#' "$RUNS/queue.tsv") runs at $NUM_ENVS worlds, $SAMPLES samples each"
python3 tools/gpu_queue.py worker
stamp "queue done"
