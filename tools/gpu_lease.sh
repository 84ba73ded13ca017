#!/usr/bin/env bash
# One GPU lease from two commands: `start` in the last staging call, then `poll` calls back to back until the lease
# ends (docs/PERFORMANCE.md, "How a lease runs"). Run from the repository root on the GPU machine.
#
#   bash tools/gpu_lease.sh start      copy the code to LEASE_ROOT (so that later calls, which copy the working tree
#                                      again, cannot change it under running jobs), unpack Warp's kernel cache
#                                      (WARP_CACHE_TAR, from tools/warp_kernel_cache.py), then in the background:
#                                      tools/gpu_learner_lease.sh (bench train / env, then the training queue) and,
#                                      once the benchmarks are done, the CUDA tests and the MPC probes beside the queue
#   bash tools/gpu_lease.sh settings   print what start would run with this environment, and start nothing
#   bash tools/gpu_lease.sh poll [S]   wait S seconds (default 0), print the jobs' state, and pack what there is into
#                                      $OUT (tools/gpu_queue.py collect): every call brings back the lease so far
#
# Settings (environment): LEASE_ROOT (~/wq), WARP_CACHE_TAR (.gpu/warp_cache.tar.gz), TRAIN_SIZES (4096: bench train
# worlds, for BENCH_METHODS: ours,mappo,ppo; with ENV_SIZES the check that shows a regression), TRAIN_LARGE_SIZES
# (8192,16384,32768: bench train of TRAIN_LARGE_METHODS, ours, into train_large.json; "" skips it), ENV_SIZES
# (4096,16384: bench env; "" skips it), NUM_ENVS (8192: the queue's worlds), LEARNER_SWEEP (none by default;
# ';'-separated override sets, each a bench train of ours at SWEEP_ENVS, default TRAIN_SIZES), CUDA_TESTS_SECONDS
# (400; 0 skips them), MPC_PROBES (';'-separated "task name key=value ..." planner settings, each evaluated on
# MPC_PROBE_EPISODES episodes (16) under MPC_PROBE_SECONDS (600: a 512-candidate probe beside training took about
# 415 s); "" runs none), RESTORE_FROM (default: every committed
# results/gpu_<card>_<date> tree, oldest first: done runs stay done, cut-off runs resume) and the queue's settings
# (tools/gpu_session.sh; RUN_OVERRIDES, none by default).
# .gpu/REVISION (git describe --always --dirty --abbrev=12, written before the lease) is the revision every record
# names. SHORT=1 (a lease of a few minutes): bench train and bench env at 4,096 of ours only, no CUDA tests or MPC
# probes beside the queue. DRY_RUN=1: the same on the CPU at tiny sizes, to check the script before a lease.
set -u
stage=${1:-}
case "$stage" in
  start|poll|settings) ;;
  *) echo "gpu_lease.sh: unknown stage '$stage' (start, poll, settings)" >&2; exit 2 ;;
esac
ROOT=${LEASE_ROOT:-$HOME/wq}
export RUNS=runs/gpu_session PYTHONUNBUFFERED=1
export PYTHONPATH="$ROOT"
# the revision the records name: the machine's copy of .git may be missing or stale, so it comes from the CPU side
# (git describe --always --dirty --abbrev=12 > .gpu/REVISION before the lease), read from the snapshot
use_snapshot_revision() {
  if [ -s "$ROOT/.gpu/REVISION" ]; then export WARP_QUAD_REVISION=$(cat "$ROOT/.gpu/REVISION"); else unset WARP_QUAD_REVISION; fi
}
[ -d "$HOME/wq-site" ] && PYTHONPATH="$HOME/wq-site:$ROOT"  # the wheels install.sh unpacked
committed_leases() {  # results/gpu_<card>_<YYYY-MM-DD>[b, c, ...: a later lease that day] trees, oldest first
  for d in results/gpu_*_20??-??-??*; do [ -d "$d" ] && echo "${d##*_} $d"; done | LC_ALL=C sort | cut -d' ' -f2 | tr '\n' ' '
}
# MPC probes try planner settings beside the queue; the queue itself evaluates each task's MPC cell (tools/gpu_queue.py
# MPC_CELLS, one planner at a time beside training). None by default: the last ones (2026-12-25: walk4 at 512
# candidates, 14 of 16 as at 256; walk2 with predictive sampling at twice the noise, 0 of 16; docs/MPC.md) left no
# setting to try next on the GPU. A probe halves the queue's speed while it runs (153-186k against 354-405k samples/s)
DEFAULT_PROBES=""
if [ "${DRY_RUN:-0}" = 1 ]; then
  export DEVICE=cpu NUM_ENVS=${NUM_ENVS:-2} TRAIN_SIZES=${TRAIN_SIZES:-2} BENCH_METHODS=${BENCH_METHODS:-ours}
  export TRAIN_LARGE_SIZES=${TRAIN_LARGE_SIZES-4}
  export SAMPLES=${SAMPLES:-240} EVAL_EPISODES=${EVAL_EPISODES:-2} PLAN_FILTER=${PLAN_FILTER:-walk4_ours_seed0}
  export LEARNER_SWEEP=${LEARNER_SWEEP-learner.num_mini_batches=2}
  PROBE_ARGS="--episodes 1 --episode-seconds 0.2"
else
  if [ "${SHORT:-0}" = 1 ]; then  # a lease of a few minutes: the 4,096-world checks, then the queue alone
    export BENCH_METHODS=${BENCH_METHODS:-ours} TRAIN_LARGE_SIZES=${TRAIN_LARGE_SIZES-}
    export CUDA_TESTS_SECONDS=${CUDA_TESTS_SECONDS:-0} MPC_PROBES=${MPC_PROBES-}
    export ENV_SIZES=${ENV_SIZES-4096}
  fi
  export DEVICE=${DEVICE:-cuda:0} NUM_ENVS=${NUM_ENVS:-8192} TRAIN_SIZES=${TRAIN_SIZES:-4096}
  # the learner issue's sizes with the graphed update (default since 0b8244f; 4,096 timed on 2026-12-24): ours at
  # 8,192-32,768 worlds, and the env step at the two sizes its target names, ours-still beside ours
  export BENCH_METHODS=${BENCH_METHODS:-ours,mappo,ppo} TRAIN_LARGE_SIZES=${TRAIN_LARGE_SIZES-8192,16384,32768}
  export ENV_SIZES=${ENV_SIZES-4096,16384}
  # no sweep by default: 2026-12-24's two (solver iterations, contact buffers, the graphed update, two mini-batches at
  # 8,192 and at 4,096 worlds; results/gpu_h200_2026-12-24*/bench/) left no learner setting to time
  export SWEEP_ENVS=${SWEEP_ENVS:-$TRAIN_SIZES}
  export LEARNER_SWEEP=${LEARNER_SWEEP-}
  PROBE_ARGS="--episodes ${MPC_PROBE_EPISODES:-16}"
  # go on from every committed lease (results/gpu_<card>_<date>), oldest first; RESTORE_FROM="" starts afresh
  export RESTORE_FROM=${RESTORE_FROM-$(committed_leases)}
fi

# key=value settings every new run gets: only those that do not change what a run learns (tools/gpu_queue.py
# NOT_LEARNING), so the runs still count as cells. None by default: the graphed update is the default since
# 2026-12-24, and 32 / 128 contact buffers trained no faster than the asset's worst case (160 / 512) that day
export RUN_OVERRIDES=${RUN_OVERRIDES-}
probes=${MPC_PROBES-$DEFAULT_PROBES}  # run beside the queue

if [ "$stage" = settings ]; then  # what `start` would run with this environment; starts nothing
  larger=${TRAIN_LARGE_SIZES:+$TRAIN_LARGE_SIZES (${TRAIN_LARGE_METHODS:-ours})}
  echo "bench train: ${TRAIN_SIZES} worlds (${BENCH_METHODS}); larger: ${larger:-none}"
  echo "bench env: ${ENV_SIZES:-none}; sweep at ${SWEEP_ENVS:-$NUM_ENVS} worlds: ${LEARNER_SWEEP:-none}; skip benchmarks: ${SKIP_BENCHMARKS:-0}"
  echo "queue: $NUM_ENVS worlds on $DEVICE, every new run with: ${RUN_OVERRIDES:-no overrides}, restored from: ${RESTORE_FROM:-nothing}"
  echo "beside the queue: CUDA tests ${CUDA_TESTS_SECONDS:-400} s; MPC probes: ${probes:-none}"
  exit 0
fi

if [ "$stage" = start ]; then
  [ -f "$ROOT/$RUNS/lease.pid" ] && kill -0 "$(cat "$ROOT/$RUNS/lease.pid")" 2>/dev/null && {
    echo "gpu_lease.sh: a lease is already running in $ROOT (pid $(cat "$ROOT/$RUNS/lease.pid"))" >&2; exit 2; }
  rm -rf "$ROOT" && mkdir -p "$ROOT" || exit 1
  tar --exclude=./.device --exclude=./runs -cf - . | tar -xf - -C "$ROOT" || exit 1  # the tree, less wheels and runs
  use_snapshot_revision
  [ -n "${WARP_QUAD_REVISION:-}" ] || echo "no .gpu/REVISION: records name the revision of the machine's .git, if any"
  echo "revision: ${WARP_QUAD_REVISION:-$(cd "$ROOT" && git describe --always --dirty --abbrev=12 2>/dev/null || echo unknown)}"
  cache=${WARP_CACHE_TAR:-.gpu/warp_cache.tar.gz}
  if [ "${DRY_RUN:-0}" = 1 ]; then
    echo "dry run: the kernel cache is for the GPU, not unpacked"
  elif [ -f "$cache" ]; then
    mkdir -p "$HOME/.cache" && tar xzf "$cache" -C "$HOME/.cache" && echo "warp kernel cache: $(du -sh "$HOME/.cache/warp" | cut -f1)"
  else
    echo "no warp kernel cache at $cache: every module compiles on first use"
  fi
  cd "$ROOT" && mkdir -p "$RUNS/bench" "$RUNS/mpc"
  setsid nohup bash -c "echo \$\$ > $RUNS/lease.pid; bash tools/gpu_learner_lease.sh" > "$RUNS/lease.log" 2>&1 < /dev/null &
  # the CUDA tests and the probes wait for the benchmarks, so that those time the card alone
  setsid nohup bash -c "
    for i in \$(seq 600); do [ -f $RUNS/benchmarks.done ] && break; sleep 2; done
    if [ ${CUDA_TESTS_SECONDS:-400} -gt 0 ]; then
      timeout ${CUDA_TESTS_SECONDS:-400} python3 -m pytest tests/test_cuda.py -q -rs -p no:cacheprovider > $RUNS/cuda_tests.log 2>&1
      echo \$? > $RUNS/cuda_tests.rc
    fi
    IFS=';' read -ra list <<< '$probes'
    for probe in \"\${list[@]}\"; do
      set -- \$probe; [ \$# -ge 2 ] || continue; task=\$1; name=\$2; shift 2; d=$RUNS/mpc/\${task}_\$name; mkdir -p \$d/eval
      timeout ${MPC_PROBE_SECONDS:-600} python3 -m warp_quad.evaluate --policy mpc --task \$task \$(for s in \"\$@\"; do printf -- '--mpc %s ' \$s; done) \
        --device $DEVICE $PROBE_ARGS --seed 0 --out \$d/eval/final_seed0.json > \$d/eval.log 2>&1
      echo \"\$task \$name: exit status \$?\"
    done" > "$RUNS/side.log" 2>&1 < /dev/null &
  sleep 2
  echo "started in $ROOT: $RUNS/lease.log (benchmarks, queue), $RUNS/side.log (CUDA tests, MPC probes)"
  exit 0
fi

# poll
cd "$ROOT" 2>/dev/null || { echo "gpu_lease.sh: no lease in $ROOT (run start first)" >&2; exit 2; }
use_snapshot_revision
sleep "${2:-0}"
echo "== $(date +%H:%M:%S) lease"; tail -n 6 "$RUNS/lease.log"
echo "== CUDA tests: exit status $(cat "$RUNS/cuda_tests.rc" 2>/dev/null || echo 'not yet')"
tail -n 4 "$RUNS/cuda_tests.log" 2>/dev/null
tail -n 4 "$RUNS/side.log" 2>/dev/null
for log in "$RUNS"/mpc/*/eval.log; do [ -f "$log" ] && { echo "== $log"; tail -c 300 "$log"; echo; }; done
echo "== queue (runs not yet started left out)"
timeout 60 python3 tools/gpu_queue.py progress --seconds 0 2>&1 | grep -v '| pending |' | awk '!seen[$0]++'
command -v nvidia-smi > /dev/null && nvidia-smi --query-gpu=name,utilization.gpu,memory.used --format=csv,noheader
if [ -n "${OUT:-}" ]; then timeout 120 python3 tools/gpu_queue.py collect "$OUT" 2>&1 | grep -v '^|' | tail -n 3; fi
exit 0
