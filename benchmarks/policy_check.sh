#!/usr/bin/env bash
# The Fetch policy check: PPO on no reward (the control), uniform random and PPO + SEMI(PA),
# 65,536 steps a run, seeds 0-1, at semi-explore's defaults, into benchmarks/results/policy_check/.
# A finished run (its agent or progress file complete) is skipped, so a rerun resumes.
#   bash benchmarks/policy_check.sh [reward ...]      (default: none random semi-pa)
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL="${MUJOCO_GL:-egl}" OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
OUT=benchmarks/results/policy_check
rewards=("$@")
[ ${#rewards[@]} -eq 0 ] && rewards=(none random semi-pa)
for reward in "${rewards[@]}"; do
  for seed in 0 1; do
    dir="$OUT/${reward}_s${seed}"
    if [ -f "$dir/curve.png" ]; then echo "done: $dir"; continue; fi
    resume=(); [ -d "$dir/checkpoint" ] && resume=(--resume)
    .venv/bin/semi-explore --env SEMI/FetchPush-RGBD-v0 --reward "$reward" --steps 65536 --seed "$seed" \
      --checkpoint-every 16 --out "$dir" --no-progress "${resume[@]}"
  done
done
