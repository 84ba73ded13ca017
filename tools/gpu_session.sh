#!/usr/bin/env bash
# One GPU lease, stage by stage: each stage is one short device call (at most 10 minutes; long work goes to a
# background job that outlives the call). Run from the repository root on the GPU machine, after
#   bash .device/3/install.sh && export PYTHONPATH=~/wq-site:$PWD
#
#   bash tools/gpu_session.sh check           CUDA tests (background job; the call follows it for CHECK_WAIT s)
#   bash tools/gpu_session.sh bench           bench env / profile / train / rmp / large env (background, after check)
#   bash tools/gpu_session.sh queue           plan the runs and start THE queue worker (waits for bench, then trains)
#   bash tools/gpu_session.sh mpc             evaluate --policy mpc on MPC_TASKS (background; after bench, beside the queue)
#   bash tools/gpu_session.sh progress [S]    status of check / bench / queue; stays S s (default 480) to keep the lease,
#                                             then collects what there is into $OUT (PROGRESS_COLLECT=0: not)
#   bash tools/gpu_session.sh collect         report + exported policies + CSVs + JSONs + logs -> tarballs in $OUT
#   bash tools/gpu_session.sh stop            stop the background jobs by their process groups
#   bash tools/gpu_session.sh dry-run         the whole pipeline on the CPU, tiny sizes (DRY_RUN=1)
#
# Settings (environment): DEVICE (cuda:0), NUM_ENVS (4096), BUDGET_WALK43 / BUDGET_WALK21 (each run's samples:
# 50e6 for walk4, walk3 and the failure tasks, 100e6 for walk2 and walk1), SAMPLES (when set, every run's budget:
# a short lease), SAVE_INTERVAL (iterations between checkpoints), EVAL_EPISODES (300), EVAL_PARALLEL (2),
# EXTRAS (1: the studies after Table 1),
# MPC_TASKS ("": e.g. "walk4 walk2" queues `evaluate --policy mpc` after Table 1), MPC_SETTINGS (planner overrides for
# both, e.g. "samples=512 gait_weight=0.1"), SIZES (bench env worlds, 1024,4096)
# and LARGE_SIZES (16384,32768, timed last, into env_large.json; empty skips them), RUNS, WARP_CACHE_TAR (a packed
# ~/.cache/warp from tools/warp_kernel_cache.py, unpacked by check).
# Every stage is safe to call twice: it reads what earlier stages left in files under $RUNS, and a job already
# running or finished is not started again (FORCE=1 reruns a finished job; a bench whose JSON exists is skipped).
set -u
cd "$(dirname "$0")/.."
stage=${1:-}
case "$stage" in
  check|bench|queue|mpc|progress|collect|stop|dry-run) ;;
  "") sed -n '2,/^set -u/p' "$0" | grep '^#' | sed 's/^# \{0,1\}//'; exit 2 ;;
  *) echo "gpu_session.sh: unknown stage '$stage' (check, bench, queue, mpc, progress, collect, stop, dry-run)" >&2; exit 2 ;;
esac
if [ -f "$HOME/wq-site/.ok" ] && [[ ":${PYTHONPATH:-}:" != *":$HOME/wq-site:"* ]]; then
  export PYTHONPATH="$HOME/wq-site:$PWD${PYTHONPATH:+:$PYTHONPATH}"
fi
export PYTHONUNBUFFERED=1
PY=${PYTHON:-python3}
export PYTHON=$PY
[ "$stage" = dry-run ] && DRY_RUN=1  # so that the defaults below, exported to the stages it calls, are the tiny ones
DRY=${DRY_RUN:-0}
if [ "$DRY" = 1 ]; then
  RUNS=${RUNS:-runs/gpu_session_dry}; DEVICE=${DEVICE:-cpu}; SIZES=${SIZES:-2}; LARGE_SIZES=${LARGE_SIZES-4}
  BENCH_STEPS=${BENCH_STEPS:-2}
  NUM_ENVS=${NUM_ENVS:-2}; RMP_ARGS="--batch 64 --min-time 0.01"; PROFILE_STEPS=2; TRAIN_ITERATIONS=1
else
  RUNS=${RUNS:-runs/gpu_session}; DEVICE=${DEVICE:-cuda:0}; SIZES=${SIZES:-1024,4096}; LARGE_SIZES=${LARGE_SIZES-16384,32768}
  BENCH_STEPS=${BENCH_STEPS:-200}; NUM_ENVS=${NUM_ENVS:-4096}; RMP_ARGS=""; PROFILE_STEPS=50; TRAIN_ITERATIONS=5
fi
export RUNS DEVICE NUM_ENVS SIZES LARGE_SIZES BENCH_STEPS DRY_RUN=$DRY
OUT=${OUT:-$RUNS/out}
case "$stage" in check|bench|queue|mpc|dry-run) mkdir -p "$RUNS/bench" ;; esac

alive() { [ -f "$RUNS/$1.pid" ] && kill -0 "$(cat "$RUNS/$1.pid")" 2>/dev/null; }

# start NAME COMMAND: run COMMAND (a bash string) as a background job in its own session, once
start() {
  local name=$1 command=$2
  if alive "$name"; then echo "$name: already running (pid $(cat "$RUNS/$name.pid"))"; return 0; fi
  if [ -f "$RUNS/$name.rc" ] && [ "${FORCE:-0}" != 1 ]; then
    echo "$name: finished earlier with exit status $(cat "$RUNS/$name.rc") (FORCE=1 to rerun)"; return 0
  fi
  rm -f "$RUNS/$name.rc"
  setsid nohup bash -c "echo \$\$ > '$RUNS/$name.pid'; $command; echo \$? > '$RUNS/$name.rc'" \
    > "$RUNS/$name.log" 2>&1 < /dev/null &
  sleep 1
  echo "$name: started, pid $(cat "$RUNS/$name.pid" 2>/dev/null || echo '?') (its process group; log $RUNS/$name.log)"
}

# follow NAME SECONDS: print the job's log as it grows until it ends or SECONDS pass
follow() {
  local name=$1 seconds=$2 waited=0
  while alive "$name" && [ "$waited" -lt "$seconds" ]; do sleep 5; waited=$((waited + 5)); done
  tail -n "${TAIL:-25}" "$RUNS/$name.log" 2>/dev/null
  if alive "$name"; then echo "$name: still running after ${seconds}s (pid $(cat "$RUNS/$name.pid"))"
  else echo "$name: exit status $(cat "$RUNS/$name.rc" 2>/dev/null || echo unknown)"; fi
}

# wait_for NAME: a job's command line that waits until job NAME is no longer running
wait_for() { echo "while [ -f '$RUNS/$1.pid' ] && kill -0 \$(cat '$RUNS/$1.pid') 2>/dev/null; do sleep 2; done"; }

gpu_line() { command -v nvidia-smi > /dev/null && nvidia-smi --query-gpu=name,memory.used,memory.total,utilization.gpu \
  --format=csv,noheader; true; }

case "$stage" in
  check)
    if [ -n "${WARP_CACHE_TAR:-}" ] && [ -f "$WARP_CACHE_TAR" ]; then  # tools/warp_kernel_cache.py's, built on the CPU
      mkdir -p "$HOME/.cache" && tar xzf "$WARP_CACHE_TAR" -C "$HOME/.cache" && echo "warp kernel cache unpacked from $WARP_CACHE_TAR"
    fi
    gpu_line | tee "$RUNS/bench/gpu.txt"
    nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv >> "$RUNS/bench/gpu.txt" 2>/dev/null
    start check "$PY -m pytest tests/test_cuda.py -q -rs"
    follow check "${CHECK_WAIT:-300}" ;;
  bench)
    b=$RUNS/bench
    start bench "$(wait_for check)
      [ -f $b/env.json ] || $PY -m warp_quad.bench env --device $DEVICE --num-envs $SIZES --steps $BENCH_STEPS --out $b/env.json
      [ -f $b/profile.json ] || $PY -m warp_quad.bench profile --device $DEVICE --num-envs $NUM_ENVS --steps $PROFILE_STEPS --out $b/profile.json
      [ -f $b/train.json ] || $PY -m warp_quad.bench train --device $DEVICE --num-envs $NUM_ENVS --iterations $TRAIN_ITERATIONS --out $b/train.json
      [ -f $b/rmp.json ] || $PY -m warp_quad.bench rmp --device $DEVICE $RMP_ARGS --out $b/rmp.json
      [ -z '$LARGE_SIZES' ] || [ -f $b/env_large.json ] || $PY -m warp_quad.bench env --device $DEVICE --num-envs $LARGE_SIZES --steps $BENCH_STEPS --out $b/env_large.json"
    follow bench "${BENCH_WAIT:-540}" ;;
  queue)
    $PY tools/gpu_queue.py plan || exit 2
    start queue "$(wait_for check); $(wait_for bench); $PY tools/gpu_queue.py worker"
    echo "worker pid (after check / bench end): $(cat "$RUNS/worker.pid" 2>/dev/null || echo 'not yet')"
    follow queue "${QUEUE_WAIT:-20}" ;;
  mpc)
    # MPC_EPISODES (16) sized so that each evaluation fits about 3 minutes at the CUDA planner defaults (docs/MPC.md);
    # a probe's folder, not the queue's cell (mpc/<task>_mpc, tools/gpu_queue.py MPC_CELLS): the campaign still
    # counts a probe for a cell whose planner settings it has
    command="$(wait_for check); $(wait_for bench)"
    for task in ${MPC_TASKS:-walk4 walk2}; do
      d=$RUNS/mpc/${task}_probe
      command="$command; mkdir -p $d; [ -f $d/eval/final_seed0.json ] || timeout --foreground ${MPC_SECONDS:-240} $PY -m warp_quad.evaluate \
        --policy mpc --task $task $(for item in ${MPC_SETTINGS:-}; do printf -- '--mpc %s ' "$item"; done)--device $DEVICE \
        --episodes ${MPC_EPISODES:-16} --seed 0 --out $d/eval/final_seed0.json \
        > $d/eval.log 2>&1; echo \"$task mpc: exit status \$?\""
    done
    start mpc "$command"
    follow mpc "${MPC_WAIT:-20}" ;;
  progress)
    for job in check bench queue mpc; do
      if alive "$job"; then echo "$job: running (pid $(cat "$RUNS/$job.pid"))"
      elif [ -f "$RUNS/$job.rc" ]; then echo "$job: exit status $(cat "$RUNS/$job.rc")"; fi
    done
    gpu_line
    if [ -f "$RUNS/queue.tsv" ]; then $PY tools/gpu_queue.py progress --seconds "${2:-480}"
    else sleep "${2:-480}"; fi
    gpu_line
    # what there is so far comes back with every progress call: machines have been taken back mid-lease
    if [ -f "$RUNS/queue.tsv" ] && [ "${PROGRESS_COLLECT:-1}" = 1 ]; then $PY tools/gpu_queue.py collect "$OUT" | tail -1; fi ;;
  collect)
    rm -rf "$OUT/results.tar.gz"* "$OUT/policies.tar.gz"*
    [ -f "$RUNS/queue.tsv" ] || $PY tools/gpu_queue.py plan
    $PY tools/gpu_queue.py collect "$OUT"
    ls -la "$OUT" ;;
  stop)
    for job in mpc queue bench check; do
      if alive "$job"; then kill -- "-$(cat "$RUNS/$job.pid")" && echo "$job: stopped process group $(cat "$RUNS/$job.pid")"; fi
    done ;;
  dry-run)
    export CHECK_WAIT=120 BENCH_WAIT=300 QUEUE_WAIT=5
    case "$RUNS" in *dry*) rm -rf "$RUNS" ;; *) echo "dry-run: RUNS=$RUNS must name a *dry* folder" >&2; exit 2 ;; esac
    for s in check bench queue; do bash "$0" "$s" || exit 1; done
    bash "$0" progress "${DRY_RUN_SECONDS:-600}" && bash "$0" collect ;;
esac
