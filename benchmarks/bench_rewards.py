"""Reward throughput: observations per second, scoring + online training, ours vs rllte-core.

Every reward scores and learns from the same synthetic rollouts: ``--n-envs`` (8) envs x
``--n-steps`` (128) steps of a 64x64 RGB image (a bright square moving over textured noise) and a
1024-sample float32 audio window (a tone whose pitch follows the square, plus noise). Each cycle
gets fresh frames (a frame seen in an earlier cycle would be served by the baselines' exact feature
cache and flatter them).

* **ours** (``semi_reward``), in two modes:

  - ``step``: per env step, exactly what the wrappers do,
    :class:`semi_reward.wrappers.common.RewardMixer` (score every term, ``observe`` = store + train
    when due, per-term reward normalization) on the batch of ``n_envs`` transitions: the reward
    is ready at every step, as Gymnasium / SB3 wrappers need;
  - ``rollout``: like rllte, once per rollout: ``score`` all ``n_steps * n_envs`` transitions in one
    call per term, one ``observe`` (which trains as the schedule says: 4 minibatches of 256 for
    1,024 transitions), then the per-env reward normalizers step by step (what a CleanRL-style
    loop that scores its rollout buffer does);
  - ``fused``: like rllte's ``compute(samples, sync=True)``, one call per rollout that scores and
    trains: ``score_and_observe`` with ``train_on="new"`` (one shuffled epoch over the rollout in
    minibatches of 256, rllte's schedule), where each transition's reward comes from the training
    forward pass of its minibatch, before that minibatch's gradient step (see
    :mod:`semi_reward.base`), then the per-env reward normalizers.
* **rllte-core 1.0.1** (``rllte.xplore.reward`` RND, ICM, Disagreement, E3B, RE3, RIDE, NGU,
  PseudoCounts, each at its defaults; 1.0.1's NGU forgets to store its ``mrs=5.0``, which the
  worker sets for it): per step ``watch`` (the
  API's per-step hook), then one ``compute(samples)`` per rollout on tensors shaped
  ``(n_steps, n_envs, 3, 64, 64)``, which normalizes, scores, trains one epoch in minibatches of 256
  and scales the rewards. rllte takes one Box observation, so it sees the **image only**; its
  modules are built on a raw ``SyncVectorEnv`` of a tiny Box-image env defined here (RND's
  constructor steps it 2,560 times to initialise its observation normalizer; not timed).

rllte-core cannot be installed beside this project's pins (it pins ``seaborn==0.12.2``; a plain
install downgrades gymnasium to 1.0.0), so it lives in its own venv, ``.venv-rllte``::

    SEMI_RLLTE=1 bash scripts/install.sh

and this script drives it as a persistent worker subprocess (``--rllte-python``; default: this
interpreter when it can ``import rllte``, else ``$RLLTE_PYTHON``, else ``.venv-rllte``). Both sides are measured in the
same run, interleaved cycle by cycle (the order rotates each cycle), with the same torch thread
count; the first ``--warmup`` cycles are discarded and the table reports the median (and best)
over the rest. Timings on a shared machine are noisy: compare the ratios. Each cycle is timed by
the wall clock and by the process's CPU time (``time.process_time``; with one torch thread, the
CPU time is what the cycle costs, free of the waits other jobs on a loaded machine cause); the
table gives both ratios.

Usage::

    python benchmarks/bench_rewards.py
    python benchmarks/bench_rewards.py --repeats 3 --rewards icm,rnd   # quicker
    python benchmarks/bench_rewards.py --warmup 10 --modes rollout,fused   # replay buffers full first

The first 10,000 transitions of each of our rewards also pay the page faults of filling its replay
buffer (about 45 ms per 1,024 image + audio transitions); ``--warmup 10`` times the steady state.

Writes ``benchmarks/results/bench_rewards.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

# ours: (label, reward spec, extra kwargs, image only?)
OUR_CONFIGS: dict[str, tuple[str, dict[str, Any], bool]] = {
    "semi-p": ("semi-p", {}, False),
    "semi-pa": ("semi-pa", {}, False),
    "icm": ("icm", {}, False),
    "icm-random": ("icm-random", {}, False),
    "disagreement": ("disagreement", {}, False),
    "rnd": ("rnd", {}, False),
    "she": ("she", {}, False),
    "noisy-agents": ("noisy-agents", {}, False),
    "e3b": ("e3b", {}, False),
    "re3": ("re3", {}, False),
    "ride": ("ride", {}, False),
    "ngu": ("ngu", {}, False),
    "pseudo-counts": ("pseudo-counts", {}, False),
    "icm [image]": ("icm", {}, True),
    "disagreement [image]": ("disagreement", {}, True),
    "rnd [image]": ("rnd", {}, True),
    "rnd [image; p=1]": ("rnd", {"update_proportion": 1.0}, True),
    "e3b [image]": ("e3b", {}, True),
    "re3 [image]": ("re3", {}, True),
    "ride [image]": ("ride", {}, True),
    "ngu [image]": ("ngu", {}, True),
    "pseudo-counts [image]": ("pseudo-counts", {}, True),
}
RLLTE_MODULES = ("RND", "ICM", "Disagreement", "E3B", "RE3", "RIDE", "NGU", "PseudoCounts")
# which rllte module each of our configurations is compared with
PEER = {"icm": "ICM", "icm-random": "ICM", "icm [image]": "ICM", "rnd": "RND", "rnd [image]": "RND",
        "rnd [image; p=1]": "RND", "disagreement": "Disagreement", "disagreement [image]": "Disagreement",
        "semi-p": "RND", "semi-pa": "RND",
        **{f"{ours}{tag}": theirs for ours, theirs in (("e3b", "E3B"), ("re3", "RE3"), ("ride", "RIDE"), ("ngu", "NGU"),
                                                       ("pseudo-counts", "PseudoCounts")) for tag in ("", " [image]")}}


# ---------------------------------------------------------------------------------- shared data
def rollout(seed: int, cycle: int, n_steps: int, n_envs: int, size: int, audio_len: int):
    """Deterministic frames ``(n_steps + 1, n_envs, size, size, 3)`` uint8, audio, and actions."""
    rng = np.random.default_rng([seed, cycle])
    t_axis = np.arange(n_steps + 1)[:, None]
    x = (rng.integers(0, size - 8, n_envs)[None, :] + 2 * t_axis) % (size - 8)
    y = (rng.integers(0, size - 8, n_envs)[None, :] + t_axis) % (size - 8)
    images = rng.integers(0, 96, (n_steps + 1, n_envs, size, size, 3), dtype=np.uint8)
    for s in range(n_steps + 1):
        for e in range(n_envs):
            images[s, e, y[s, e]:y[s, e] + 8, x[s, e]:x[s, e] + 8] = 255
    tt = np.arange(audio_len) / 16000.0
    freq = 200.0 + 20.0 * x[..., None]
    audio = (0.5 * np.sin(2 * np.pi * freq * tt) + 0.05 * rng.standard_normal((n_steps + 1, n_envs, audio_len)))
    actions = rng.integers(0, 6, (n_steps, n_envs))
    return images, audio.astype(np.float32), actions


def checksum(images: np.ndarray) -> int:
    return int(images[:, :, ::7, ::7].astype(np.int64).sum())


# ---------------------------------------------------------------------------------- rllte worker
def rllte_worker(cfg: dict[str, Any]) -> None:
    """Runs inside the rllte venv: builds the modules, then times one module-cycle per command."""
    import gymnasium as gym
    import torch as th
    from gymnasium import spaces
    from rllte.xplore import reward as rllte_reward

    th.set_num_threads(cfg["threads"])
    size = cfg["image_size"]

    class TinyImageEnv(gym.Env):
        def __init__(self):
            self.observation_space = spaces.Box(0, 255, (3, size, size), np.uint8)
            self.action_space = spaces.Discrete(6)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            return self.np_random.integers(0, 256, (3, size, size), dtype=np.uint8), {}

        def step(self, action):
            return self.np_random.integers(0, 256, (3, size, size), dtype=np.uint8), 0.0, False, False, {}

    envs = gym.vector.SyncVectorEnv([TinyImageEnv for _ in range(cfg["n_envs"])])
    th.manual_seed(0)
    modules = {name: getattr(rllte_reward, name)(envs, device="cpu") for name in cfg["modules"]}
    if "NGU" in modules and not hasattr(modules["NGU"], "mrs"):
        modules["NGU"].mrs = 5.0  # rllte-core 1.0.1's NGU never stores its `mrs` argument (default 5.0)
    from importlib.metadata import version

    print(json.dumps({"ready": True, "version": version("rllte-core"), "torch": th.__version__}), flush=True)
    n_steps, n_envs = cfg["n_steps"], cfg["n_envs"]
    for line in sys.stdin:
        cmd = json.loads(line)
        if cmd.get("quit"):
            break
        images, _, actions = rollout(cfg["seed"], cmd["cycle"], n_steps, n_envs, size, cfg["audio_len"])
        obs = th.as_tensor(images).permute(0, 1, 4, 2, 3).float()  # channels-first, as rllte stores them
        act = th.as_tensor(actions)
        zeros = th.zeros(n_steps, n_envs)
        module = modules[cmd["module"]]
        t0, c0 = time.perf_counter(), time.process_time()
        for s in range(n_steps):
            module.watch(obs[s], act[s], zeros[s], zeros[s], zeros[s], obs[s + 1])
        samples = {"observations": obs[:-1], "actions": act, "rewards": zeros, "terminateds": zeros,
                   "truncateds": zeros, "next_observations": obs[1:]}
        rewards = module.compute(samples, sync=True)
        seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
        print(json.dumps({"module": cmd["module"], "cycle": cmd["cycle"], "seconds": seconds, "cpu_seconds": cpu,
                          "checksum": checksum(images), "finite": bool(th.isfinite(rewards).all())}), flush=True)


class RllteClient:
    def __init__(self, python: str, cfg: dict[str, Any]):
        env = dict(os.environ, PYTHONPATH="")
        self.proc = subprocess.Popen([python, __file__, "--worker", json.dumps(cfg)], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True, env=env)
        self.info = self._read()

    def _read(self) -> dict[str, Any]:
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the rllte worker exited (code {self.proc.poll()}); run it by hand to see why")
        return json.loads(line)

    def run(self, module: str, cycle: int) -> dict[str, Any]:
        self.proc.stdin.write(json.dumps({"module": module, "cycle": cycle}) + "\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self) -> None:
        try:
            self.proc.stdin.write(json.dumps({"quit": True}) + "\n")
            self.proc.stdin.flush()
            self.proc.wait(timeout=30)
        except Exception:  # pragma: no cover
            self.proc.kill()


def find_rllte_python(arg: str | None) -> str | None:
    """``--rllte-python``, else this interpreter if it imports rllte, else ``$RLLTE_PYTHON``, else the
    project's ``.venv-rllte`` (``SEMI_RLLTE=1 bash scripts/install.sh``) when it exists."""
    if arg:
        return arg
    try:
        import rllte  # noqa: F401

        return sys.executable
    except ImportError:
        pass
    local = ROOT / ".venv-rllte" / "bin" / "python"
    return os.environ.get("RLLTE_PYTHON") or (str(local.relative_to(ROOT)) if local.exists() else None)


# ---------------------------------------------------------------------------------- ours
class Ours:
    def __init__(self, label: str, cfg: dict[str, Any], mode: str = "step"):
        from gymnasium import spaces

        from semi_reward import make_reward
        from semi_reward.normalization import RewardNormalizer
        from semi_reward.wrappers.common import RewardMixer

        spec, kwargs, image_only = OUR_CONFIGS[label]
        if mode == "fused":  # an epoch over each rollout (rllte's schedule), rewards from training
            kwargs = {**kwargs, "train_on": "new"}
        size = cfg["image_size"]
        self.space = spaces.Dict({"image": spaces.Box(0, 255, (size, size, 3), np.uint8),
                                  "audio": spaces.Box(-1.0, 1.0, (cfg["audio_len"],), np.float32)})
        modalities = {"image": "image"} if image_only else {"image": "image", "audio": "audio"}
        self.reward = make_reward(spec, self.space, spaces.Discrete(6), modalities=modalities, seed=0, **kwargs)
        self.mixer = RewardMixer(self.reward, cfg["n_envs"])
        self.normalizers = {name: RewardNormalizer(cfg["n_envs"]) for name, _, _ in self.reward.terms()}
        self.cfg = cfg
        self.mode = mode

    def run(self, cycle: int) -> dict[str, Any]:
        # imported here: the rllte worker runs this file without semi_reward
        from semi_reward import Episodes
        from semi_reward.rewards.combined import score_part

        c = self.cfg
        images, audio, actions = rollout(c["seed"], cycle, c["n_steps"], c["n_envs"], c["image_size"], c["audio_len"])
        finite = True
        if self.mode in ("rollout", "fused"):
            flat = {"image": images.reshape(-1, *images.shape[2:]), "audio": audio.reshape(-1, audio.shape[-1])}
            k = c["n_steps"] * c["n_envs"]
            o = {key: v[:k] for key, v in flat.items()}
            n = {key: v[c["n_envs"]:] for key, v in flat.items()}
            a = actions.reshape(-1)
            # an episodic reward's streams are the envs, their episodes going on (rllte sees no episode end)
            episodes = Episodes(np.tile(np.arange(c["n_envs"]), c["n_steps"]), np.zeros(k, bool))
            t0, c0 = time.perf_counter(), time.process_time()
            if self.mode == "fused":
                totals = [(name, w, term.score_and_observe(o, a, n)[0]["total"].reshape(c["n_steps"], c["n_envs"]))
                          for name, w, term in self.reward.terms()]
            else:
                totals = [(name, w, score_part(term, o, a, n, episodes)["total"].reshape(c["n_steps"], c["n_envs"]))
                          for name, w, term in self.reward.terms()]
                self.reward.observe(o, a, n)
            for s in range(c["n_steps"]):
                r = sum(w * self.normalizers[name](tot[s]) for name, w, tot in totals)
                finite &= bool(np.isfinite(r).all())
            return {"seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0,
                    "checksum": checksum(images), "finite": finite}
        t0, c0 = time.perf_counter(), time.process_time()
        for s in range(c["n_steps"]):
            r, _ = self.mixer({"image": images[s], "audio": audio[s]}, actions[s],
                              {"image": images[s + 1], "audio": audio[s + 1]})
            finite &= bool(np.isfinite(r).all())
        return {"seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0,
                "checksum": checksum(images), "finite": finite}


# ---------------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n-envs", type=int, default=8)
    p.add_argument("--n-steps", type=int, default=128)
    p.add_argument("--image-size", type=int, default=64)
    p.add_argument("--audio-len", type=int, default=1024)
    p.add_argument("--repeats", type=int, default=5, help="timed cycles per reward (after the warm-up)")
    p.add_argument("--warmup", type=int, default=1, help="cycles discarded first")
    p.add_argument("--threads", type=int, default=1, help="torch threads, both sides")
    p.add_argument("--rewards", default=",".join(OUR_CONFIGS),
                   help=f"comma-separated configurations of ours, from: {', '.join(OUR_CONFIGS)}")
    p.add_argument("--modes", default="step,rollout,fused",
                   help="modes of ours, comma-separated: step, rollout, fused (see the module docstring)")
    p.add_argument("--rllte-python", default=None, help="python of a venv with rllte-core installed")
    p.add_argument("--no-rllte", action="store_true", help="measure ours only")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_rewards.json"))
    p.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    cfg = {"n_envs": args.n_envs, "n_steps": args.n_steps, "image_size": args.image_size,
           "audio_len": args.audio_len, "threads": args.threads, "seed": args.seed}
    if args.worker is not None:
        rllte_worker(json.loads(args.worker))
        return 0

    import torch

    torch.set_num_threads(args.threads)
    labels = [s.strip() for s in args.rewards.split(",") if s.strip()]
    unknown = [s for s in labels if s not in OUR_CONFIGS]
    if unknown:
        p.error(f"unknown configurations {unknown}; choose from {list(OUR_CONFIGS)}")
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    if not modes or any(m not in ("step", "rollout", "fused") for m in modes):
        p.error(f"--modes takes a comma-separated subset of step, rollout, fused; got {args.modes!r}")
    ours = {f"{label} ({mode})": Ours(label, cfg, mode) for mode in modes for label in labels}
    peers = [m for m in RLLTE_MODULES if m in {PEER.get(label) for label in labels}]  # rllte's modules compared
    client = None
    if not args.no_rllte:
        python = find_rllte_python(args.rllte_python)
        if python is None:
            print("rllte-core not found: pass --rllte-python (see the module docstring) or --no-rllte", file=sys.stderr)
            return 2
        print(f"starting the rllte worker ({python}) ...", flush=True)
        client = RllteClient(python, {**cfg, "modules": peers})
    load_before = os.getloadavg()
    jobs = [("ours", name) for name in ours] + ([("rllte", m) for m in peers] if client else [])
    times: dict[tuple[str, str], list[float]] = {j: [] for j in jobs}
    cpu_times: dict[tuple[str, str], list[float]] = {j: [] for j in jobs}
    obs_per_cycle = args.n_envs * args.n_steps
    try:
        for cycle in range(args.warmup + args.repeats):
            shift = cycle % len(jobs)
            for side, name in jobs[shift:] + jobs[:shift]:  # rotate the order: no side always goes first
                res = ours[name].run(cycle) if side == "ours" else client.run(name, cycle)
                if res["checksum"] != checksum(rollout(args.seed, cycle, args.n_steps, args.n_envs,
                                                       args.image_size, args.audio_len)[0]):
                    raise RuntimeError(f"{side} {name} saw different observations in cycle {cycle}")
                if not res["finite"]:
                    raise RuntimeError(f"{side} {name} returned non-finite rewards in cycle {cycle}")
                if cycle >= args.warmup:
                    times[(side, name)].append(res["seconds"])
                    cpu_times[(side, name)].append(res["cpu_seconds"])
            print(f"cycle {cycle + 1}/{args.warmup + args.repeats} done", flush=True)
    finally:
        if client is not None:
            client.close()

    def rate(side: str, name: str, how, clock=times) -> float:
        return obs_per_cycle / how(clock[(side, name)])

    rows = []
    for side, name in jobs:
        med, best = rate(side, name, statistics.median), rate(side, name, min)
        cpu_med = rate(side, name, statistics.median, cpu_times)
        row = {"side": side, "name": name, "obs_per_s_median": med, "obs_per_s_best": best,
               "obs_per_cpu_s_median": cpu_med, "seconds": times[(side, name)],
               "cpu_seconds": cpu_times[(side, name)]}
        peer = PEER.get(name.rsplit(" (", 1)[0]) if side == "ours" and client is not None else None
        if peer is not None:  # the audio-visual peers have no rllte counterpart
            row["peer"] = f"rllte {peer}"
            row["ratio_median"] = med / rate("rllte", peer, statistics.median)
            row["ratio_best"] = best / rate("rllte", peer, min)
            row["ratio_cpu_median"] = cpu_med / rate("rllte", peer, statistics.median, cpu_times)
        rows.append(row)
    print()
    print(f"{'reward (mode)':36s} {'obs/s median':>13s} {'obs/s best':>11s} {'obs/cpu-s':>10s}   {'vs':18s} "
          f"{'ratio med':>9s} {'ratio best':>10s} {'ratio cpu':>9s}")
    for row in rows:
        label = f"{'ours' if row['side'] == 'ours' else 'rllte'} {row['name']}"
        extra = (f"   {row['peer']:18s} {row['ratio_median']:9.2f} {row['ratio_best']:10.2f} {row['ratio_cpu_median']:9.2f}"
                 if "peer" in row else "")
        print(f"{label:36s} {row['obs_per_s_median']:13.0f} {row['obs_per_s_best']:11.0f} "
              f"{row['obs_per_cpu_s_median']:10.0f}{extra}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"command": " ".join([Path(sys.executable).name, *sys.argv]), "config": cfg, "repeats": args.repeats,
            "warmup": args.warmup, "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
            "torch": torch.__version__, "rllte": client.info if client else None,
            "load_average_1min": {"start": load_before[0], "end": os.getloadavg()[0]},
            "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    out.write_text(json.dumps({"meta": meta, "rows": rows}, indent=2))
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
