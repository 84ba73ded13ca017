#!/usr/bin/env bash
# The GPU measurements behind docs/PERFORMANCE.md. Run on the GPU machine from the project root:
#   bash tools/gpu_session.sh STAGE OUT_DIR      (STAGE: check | env | rmp | train | mpc)
set -uo pipefail
stage=$1; out=${2:-runs/gpu}; mkdir -p "$out"
export PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv | tee "$out/gpu_$stage.txt"
case "$stage" in
  check) python -m pytest tests/test_cuda.py -q -x 2>&1 | tail -5 ;;
  env)   python -m warp_quad.bench env --device cuda:0 --num-envs "${SIZES:-1024,4096,16384}" --steps "${STEPS:-200}" \
           --out "$out/env_cuda0.json" ;;
  rmp)   python -m warp_quad.bench rmp --device cuda:0 --batch 1024,16384,262144,1048576 --out "$out/rmp_cuda0.json" ;;
  train) timeout "${TRAIN_SECONDS:-300}" python -m warp_quad.train --task walk4 --method ours --device cuda:0 \
           --num-envs 4096 --max-samples "${TRAIN_SAMPLES:-30000000}" --run-dir "$out/walk4_ours_gpu" --no-progress \
           2>&1 | tail -20 ;;
  mpc)   for task in ${MPC_TASKS:-walk4 walk2}; do
           timeout "${MPC_SECONDS:-240}" python -m warp_quad.evaluate --policy mpc --task "$task" --device cuda:0 \
             --episodes "${MPC_EPISODES:-16}" --seed 0 --out "$out/eval_${task}_mpc_seed0.json" 2>&1 | tail -4
         done ;;
esac
