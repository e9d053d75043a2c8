#!/usr/bin/env bash
# The Fetch policy check: PPO on no reward (the control), uniform random and PPO + SEMI(PA),
# 65,536 steps a run, seeds 0-1, at semi-explore's defaults, into benchmarks/results/policy_check/;
# and the random policy at the old view (external_camera_0, no gripper box), which Table 1's
# earlier campaigns compared with; and PPO on no reward and PPO + SEMI(PA) with the Gaussian's
# mean unbounded (--no-bounded-mean), as semi-explore ran before it bounded the mean; <reward>-gsde8
# explores with gSDE (--sde-sample-freq 8); <reward>-t0.1 trains SEMI at its old temperature;
# <reward>-rgbda runs on SEMI/FetchPush-RGBDA-v0 (the same task with contact sound). A finished run (its curve written) is skipped, an interrupted
# one resumes from its checkpoint, so a rerun picks up where it stopped.
#   bash benchmarks/policy_check.sh [reward ...]  (default: none random semi-pa random-old-view none-unbounded semi-pa-unbounded)
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL="${MUJOCO_GL:-egl}" OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
OUT=benchmarks/results/policy_check
rewards=("$@")
[ ${#rewards[@]} -eq 0 ] && rewards=(none random semi-pa random-old-view none-unbounded semi-pa-unbounded)
for name in "${rewards[@]}"; do
  reward="$name"; extra=(); env=SEMI/FetchPush-RGBD-v0
  if [ "$name" = random-old-view ]; then reward=random; extra=(--env-kwargs '{"camera": "external_camera_0"}'); fi
  if [ "${name%-unbounded}" != "$name" ]; then reward="${name%-unbounded}"; extra=(--no-bounded-mean); fi
  if [ "${name%-gsde8}" != "$name" ]; then reward="${name%-gsde8}"; extra=(--sde-sample-freq 8); fi
  if [ "${name%-rgbda}" != "$name" ]; then reward="${name%-rgbda}"; env=SEMI/FetchPush-RGBDA-v0; fi
  if [ "${name%-t0.1}" != "$name" ]; then reward="${name%-t0.1}"; extra=(--reward-kwargs '{"temperature": 0.1}'); fi
  for seed in 0 1; do
    dir="$OUT/${name}_s${seed}"
    if [ -f "$dir/curve.png" ]; then echo "done: $dir"; continue; fi
    resume=(--overwrite); [ -d "$dir/checkpoint" ] && resume=(--resume)
    .venv/bin/semi-explore --env "$env" --reward "$reward" --steps 65536 --seed "$seed" \
      --checkpoint-every 16 --out "$dir" --no-progress "${resume[@]}" "${extra[@]}"
  done
done
