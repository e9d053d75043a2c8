"""What a resume costs: the checkpoint's size and the time to bring the envs back, by state and by replay.

A ``semi-explore`` run (FetchPush-RGBD, PPO + SEMI(PA), defaults, a checkpoint every iteration) is
stopped after ``--steps`` env steps, right after its checkpoint; then, in this process, the envs
of a freshly built run are brought to that checkpoint twice: from the envs' saved states
(:mod:`semi_envs.env_state`, the default) and by replaying the recorded actions (the fallback for
envs without the protocol; its actions are recorded by a second, identical run with the protocol
switched off). Reported: the checkpoint's files and bytes, and the wall time of
:func:`semi_gym.checkpoint.restore_envs` (reward model and buffer loading included) each way.

    python benchmarks/bench_resume.py --steps 4096 61440     # both ways (or --how states / --how replay)
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from _report import RESULTS, command, machine, write_result  # benchmarks/_report.py: run as scripts


def _stopped_run(out: Path, steps: int, replay: bool) -> None:
    """Run until ``steps`` env steps, checkpointing every iteration, then stop (as a kill would)."""
    from semi_gym import checkpoint
    from semi_gym.explore import run_explore
    from semi_gym.run_config import ExploreConfig

    config = ExploreConfig(steps=steps + 512, checkpoint_every=1, out=str(out), progress=False, verbose=0,
                           overwrite=True)
    iterations = steps // (config.n_envs * config.n_steps)
    real_has = checkpoint.has_state

    class Stop(Exception):
        pass

    real_start = checkpoint.CheckpointCallback._on_rollout_start

    def start(self):  # stop right after the checkpoint at the start of the next rollout
        real_start(self)
        if len(self.exploration.rows) >= iterations:
            raise Stop

    checkpoint.CheckpointCallback._on_rollout_start = start
    if replay:
        checkpoint.has_state = lambda env: False
    try:
        run_explore(config)
    except Stop:
        pass
    finally:
        checkpoint.CheckpointCallback._on_rollout_start = real_start
        checkpoint.has_state = real_has


def _restore_seconds(out: Path) -> tuple[float, str]:
    """Build the run's env and reward afresh and time bringing them to the checkpoint."""
    import dataclasses
    import json

    from semi_gym.checkpoint import load_checkpoint, restore_envs
    from semi_gym.envs import make_vec_env
    from semi_gym.run_config import ExploreConfig
    from semi_gym.sb3_backend import build_reward_env
    from semi_gym.vec_wrappers import ActionRecorder

    config = ExploreConfig(**json.loads((out / "config.json").read_text()))
    state = load_checkpoint(out, dataclasses.asdict(config))
    venv = make_vec_env(config.env, config.n_envs, seed=config.seed, env_kwargs=config.env_kwargs)
    recorder = ActionRecorder(venv)
    wrapped, _, _ = build_reward_env(config, recorder)
    t0 = time.perf_counter()
    how = restore_envs(wrapped, recorder, state)
    seconds = time.perf_counter() - t0
    wrapped.close()
    return seconds, how


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, nargs="+", default=[4096, 61440])
    parser.add_argument("--how", nargs="+", default=["states", "replay"], choices=["states", "replay"])
    parser.add_argument("--work", default="runs/bench_resume")
    parser.add_argument("--out", default=str(RESULTS / "bench_resume.json"))
    args = parser.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    rows = []
    for steps in args.steps:
        row = {"steps": steps}
        for how in args.how:
            out = Path(args.work) / f"{how}_{steps}"
            _stopped_run(out, steps, replay=how == "replay")
            folder = out / "checkpoint"
            files = {p.name: p.stat().st_size for p in sorted(folder.iterdir())}
            seconds, used = _restore_seconds(out)
            assert used == how, (used, how)
            row[how] = {"files": files, "bytes": sum(files.values()), "restore_s": round(seconds, 2)}
            print(f"{steps} steps, {how}: checkpoint {sum(files.values()) / 1e6:.1f} MB {files}, "
                  f"restore {seconds:.2f} s", flush=True)
        rows.append(row)
    result = {"benchmark": "bench_resume", "command": command("bench_resume.py", argv), "machine": machine(),
              "env": "SEMI/FetchPush-RGBD-v0", "reward": "semi-pa", "rows": rows}
    write_result(args.out, result)
    return result


if __name__ == "__main__":
    main()
