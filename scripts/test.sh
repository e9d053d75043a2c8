#!/usr/bin/env bash
# Set up (if needed) and run the default test suite. Extra arguments go to pytest.
# SEMI_RLLIB=1: the RLlib environment's selection instead (.venv-rllib, gymnasium 1.2.2).
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
if [ "${SEMI_RLLIB:-0}" = "1" ]; then
  # The RLlib environment (gymnasium 1.2.2): the env checks, the reward core and wrappers, and the
  # RLlib tests (about 3 min in one process; the RLlib tests start a local Ray instance of 2 CPUs).
  SEMI_RLLIB=1 bash scripts/install.sh
  exec "${SEMI_RLLIB_VENV:-.venv-rllib}/bin/python" -m pytest -p no:cacheprovider \
    tests/semi_envs/test_envs.py tests/semi_reward/test_reward_core.py tests/semi_reward/wrappers/test_reward_wrappers.py \
    tests/semi_reward/rllib tests/semi_gym/test_rllib_backend.py tests/semi_gym/test_ray_cluster.py "$@"
fi
bash scripts/install.sh
exec "${SEMI_VENV:-.venv}/bin/python" -m pytest -n 2 "$@"
