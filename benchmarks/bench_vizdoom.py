"""Cost of the env around ViZDoom: SEMI/<Scenario>-VizDoom-AV-v0 against ViZDoom's own Python loop.

The raw loop is what a user of ViZDoom's Python API writes: ``make_action(buttons, 4)``, then
``get_state()`` and its ``screen_buffer``, ``audio_buffer`` and ``game_variables``, with the
scenario's ``.cfg``, the same render resolution (160 x 120), 4 tics a step, the audio buffer on
at 22,050 Hz and the env's engine settings (``+snd_efx 0``, music volume 0, OpenAL without
dither), so that the ratio is the cost of the Python side; a second raw loop runs ViZDoom's
default engine settings (dither on) for reference. The env runs through ``gym.make`` (its
wrappers included) in two settings:

* ``like-for-like``: ``image_size=None, sample_rate=22050``, the raw loop's arrays as
  observations (uint8 screen; float32 audio, channels first, no resampling);
* ``defaults``: 64 x 64 area-averaged image, stereo audio resampled to 16 kHz.

All run random actions (uniform over NOOP and the buttons), resets included, interleaved in
rounds in this one process; rates are env steps per wall-clock second (the engine is another
process, so the Python process's CPU time would miss most of the work). The overhead is the
median over rounds of the round's raw rate over the env's (load drifts between rounds more than
within one); the rates reported are medians. Last, an ``AsyncVectorEnv`` of 2 subprocesses with the default options (total env steps
per second of the vector env, 2 engine processes and 2 workers on the machine's cores). Results go
to ``benchmarks/results/bench_vizdoom.json``.

Usage::

    python benchmarks/bench_vizdoom.py                         # BasicAudio, 15 rounds of 0.5 s
    python benchmarks/bench_vizdoom.py --scenario MyWayHome --rounds 5 --seconds 3
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from _report import command, machine, write_result  # benchmarks/_report.py: run as scripts

import semi_envs  # noqa: F401  (registers the ids)
from semi_envs.vizdoom import SCENARIOS, env_id

__all__ = ["main", "raw_game"]


def raw_game(scenario: str, workdir: str, env_engine: bool = True) -> Any:
    """ViZDoom's own ``DoomGame`` for ``scenario`` at 160 x 120, 4-tic audio at 22,050 Hz, started.

    With ``env_engine`` the engine runs as the env's does (music volume 0, OpenAL without
    dither: :mod:`semi_envs.vizdoom.game`), so that the comparison measures only the Python side;
    without, as ViZDoom's defaults have it (dither on), plus the ``+snd_efx 0`` it needs here.
    """
    import vizdoom as vzd

    from semi_envs.vizdoom import game as doom

    game = vzd.DoomGame()
    game.load_config(os.path.join(vzd.scenarios_path, f"{SCENARIOS[scenario].config}.cfg"))
    game.set_doom_config_path(os.path.join(workdir, "vizdoom.ini"))
    game.set_window_visible(False)
    game.set_screen_format(vzd.ScreenFormat.RGB24)
    game.set_screen_resolution(vzd.ScreenResolution.RES_160X120)
    game.set_audio_buffer_enabled(True)
    game.set_audio_sampling_rate(vzd.SamplingRate.SR_22050)
    game.set_audio_buffer_size(4)
    if env_engine:
        game.add_game_args(doom.game_args(music=False, cheats=False))
        doom.start_game(vzd, game, workdir)  # from workdir, with its OpenAL config
    else:
        game.add_game_args(doom.EFX_WORKAROUND)
        previous = os.getcwd()
        os.chdir(workdir)  # the engine writes ./_vizdoom; keep it out of the caller's directory
        try:
            game.init()
        finally:
            os.chdir(previous)
    return game


def _raw_rate(game: Any, seconds: float, rng: np.random.Generator) -> float:
    n = game.get_available_buttons_size()
    rows = [[0.0] * n] + [[float(i == j) for j in range(n)] for i in range(n)]
    actions = rng.integers(len(rows), size=100_000).tolist()
    game.new_episode()
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(50):
            game.make_action(rows[actions[steps % len(actions)]], 4)
            steps += 1
            if game.is_episode_finished():
                game.new_episode()
            else:
                state = game.get_state()
                _ = state.screen_buffer, state.audio_buffer, state.game_variables
    return steps / (time.perf_counter() - t0)


def _env_rate(env: gym.Env, seconds: float, rng: np.random.Generator) -> float:
    env.reset()  # unseeded: a seeded reset would restart the engine (seeded once, in main)
    actions = rng.integers(int(env.action_space.n), size=100_000).tolist()
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(50):
            _, _, terminated, truncated, _ = env.step(actions[steps % len(actions)])
            steps += 1
            if terminated or truncated:
                env.reset()
    return steps / (time.perf_counter() - t0)


def _vector_rate(scenario: str, seconds: float, rng: np.random.Generator) -> float:
    envs = gym.vector.AsyncVectorEnv([lambda: gym.make(env_id(scenario)) for _ in range(2)])
    try:
        envs.reset(seed=int(rng.integers(2**31 - 1)))
        n = int(envs.single_action_space.n)
        for _ in range(20):  # warm-up: both engines running
            envs.step(rng.integers(n, size=2))
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            envs.step(rng.integers(n, size=2))
            steps += 2
        return steps / (time.perf_counter() - t0)
    finally:
        envs.close()


def main(argv: list[str] | None = None) -> dict:
    """Run the benchmark, print a table, write the JSON; return the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="BasicAudio", choices=sorted(SCENARIOS))
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--seconds", type=float, default=0.5, help="wall seconds per measurement")
    parser.add_argument(
        "--out", default=str(Path(__file__).parent / "results" / "bench_vizdoom.json")
    )
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    workdir = tempfile.mkdtemp(prefix="bench_vizdoom_")
    game = raw_game(args.scenario, workdir)
    default_workdir = tempfile.mkdtemp(prefix="bench_vizdoom_")
    default_game = raw_game(args.scenario, default_workdir, env_engine=False)
    envs = {
        "like-for-like (image_size=None, sample_rate=22050)": gym.make(
            env_id(args.scenario), image_size=None, sample_rate=22050
        ),
        "defaults (64x64, 16 kHz stereo)": gym.make(env_id(args.scenario)),
    }
    raw_name = "ViZDoom raw loop (160x120, 22,050 Hz int16), env's engine settings"
    default_name = "ViZDoom raw loop, ViZDoom's default engine settings (dither on)"
    rates: dict[str, list[float]] = {raw_name: [], **{name: [] for name in envs}}
    rates[default_name] = []
    for env in envs.values():
        env.reset(seed=int(rng.integers(2**31 - 1)))
    try:
        for _ in range(args.rounds):
            rates[raw_name].append(_raw_rate(game, args.seconds, rng))
            for name, env in envs.items():
                rates[name].append(_env_rate(env, args.seconds, rng))
            rates[default_name].append(_raw_rate(default_game, args.seconds, rng))
    finally:
        game.close()
        default_game.close()
        for env in envs.values():
            env.close()
        for path in (workdir, default_workdir):
            shutil.rmtree(path, ignore_errors=True)
    rows = []
    for name, values in rates.items():
        # The ratio of each round's raw rate to the env's, then the median over rounds: the load
        # of a shared machine drifts between rounds far more than within one.
        ratios = [raw / env for raw, env in zip(rates[raw_name], values, strict=True)]
        rows.append(
            {
                "env": name,
                "steps_per_s": statistics.median(values),
                "overhead_vs_raw": statistics.median(ratios),
                "rounds": values,
            }
        )
    vector = _vector_rate(args.scenario, args.seconds * 2, rng)
    rows.append(
        {
            "env": "AsyncVectorEnv, 2 subprocesses, defaults (total env steps/s)",
            "steps_per_s": vector,
            "overhead_vs_raw": None,
            "rounds": [vector],
        }
    )
    print(f"{args.scenario}, frame_skip 4, {platform.platform()}")
    print(f"{'env':70s} {'steps/s':>9s} {'raw/env':>8s}")
    for row in rows:
        ratio = "" if row["overhead_vs_raw"] is None else f"{row['overhead_vs_raw']:8.2f}"
        print(f"{row['env']:70s} {row['steps_per_s']:9,.0f} {ratio}")
    result = {"command": command("bench_vizdoom.py", argv), "args": vars(args), "machine": machine(), "rows": rows}
    write_result(args.out, result)
    return result


if __name__ == "__main__":
    main()
