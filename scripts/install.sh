#!/usr/bin/env bash
# Idempotent set-up on a fresh Debian machine: system GL libraries for headless MuJoCo, OpenAL for
# ViZDoom's sound, a virtual environment in .venv with the CPU torch wheel, and the project with
# all extras.
# SEMI_RLLIB=1 builds the Ray RLlib environment instead, in .venv-rllib (SEMI_RLLIB_VENV): ray's
# rllib extra pins gymnasium 1.2.2, so it never goes into .venv (see docs/rllib.md).
# SEMI_RLLTE=1 builds rllte-core 1.0.1 in .venv-rllte (SEMI_RLLTE_VENV), the peer that
# benchmarks/bench_rewards.py measures against: its own pins (seaborn 0.12.2, an older gymnasium)
# stay away from ours.
set -euo pipefail
cd "$(dirname "$0")/.."
RLLIB="${SEMI_RLLIB:-0}"
RLLTE="${SEMI_RLLTE:-0}"
if [ "$RLLIB" = "1" ]; then VENV="${SEMI_RLLIB_VENV:-.venv-rllib}"; else VENV="${SEMI_VENV:-.venv}"; fi
if [ "$RLLTE" = "1" ]; then
  VENV="${SEMI_RLLTE_VENV:-.venv-rllte}"
  [ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
  "$VENV/bin/python" -m pip install -q --upgrade pip >/dev/null
  "$VENV/bin/python" -m pip install -q torch==2.13.0
  # --no-deps: rllte-core's own pins would downgrade gymnasium; these are what its rewards import
  "$VENV/bin/python" -m pip install -q --no-deps rllte-core==1.0.1
  "$VENV/bin/python" -m pip install -q termcolor pynvml==11.5.0 gymnasium==1.4.0 numpy
  echo "[install] done: $("$VENV/bin/python" -c 'import importlib.metadata as m, rllte.xplore.reward, torch; print("rllte-core", m.version("rllte-core"), "torch", torch.__version__)')"
  exit 0
fi

need_apt=()
for pkg in libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6 ffmpeg libopenal1; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need_apt+=("$pkg")
done
if [ ${#need_apt[@]} -gt 0 ]; then
  if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null; then
    echo "[install] apt-get install ${need_apt[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need_apt[@]}" >/dev/null
  else
    echo "[install] missing Debian packages: ${need_apt[*]} (run as root: apt-get install ${need_apt[*]})" >&2
  fi
fi

if [ ! -x "$VENV/bin/python" ]; then
  echo "[install] creating $VENV"
  python3 -m venv "$VENV"
fi
PY="$VENV/bin/python"
"$PY" -m pip install -q --upgrade pip >/dev/null
# The CPU wheel first: any other torch requirement would pull a multi-GB CUDA build.
"$PY" -m pip install -q torch==2.13.0
if [ "$RLLIB" = "1" ]; then
  "$PY" -m pip install -q -e ".[all,test,rllib]"  # resolves gymnasium to ray's pin, 1.2.2
  echo "[install] done: $("$PY" -c 'import torch, gymnasium, mujoco, ray; print("torch", torch.__version__, "gymnasium", gymnasium.__version__, "mujoco", mujoco.__version__, "ray", ray.__version__)')"
  exit 0
fi
"$PY" -m pip install -q -e ".[all,test,lint,torchrl,skrl,tianshou]"  # torchrl, skrl, tianshou: their integration tests
echo "[install] done: $("$PY" -c 'import torch, gymnasium, mujoco; print("torch", torch.__version__, "gymnasium", gymnasium.__version__, "mujoco", mujoco.__version__)')"
