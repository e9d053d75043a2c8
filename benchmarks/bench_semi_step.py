"""Per-call cost of SEMI inside a wrapper: ``score`` and ``observe`` (with its training) vs batch size.

Synthetic 64x64 RGB (uint8) + 1,024 float32 audio samples, Discrete(4) actions, default SEMI(PA)
settings unless overridden. For each number of envs B it times ``score`` of B transitions (what a
wrapper does at every env step), ``observe`` of B transitions without training, and one training
round (``update(1)``: one minibatch of ``batch_size``); it prints a table and writes JSON to
``benchmarks/results/semi_step.json``.

    python benchmarks/bench_semi_step.py --envs 1 4 8 16 --repeats 200
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import torch
from _report import RESULTS  # benchmarks/_report.py: run as scripts
from gymnasium import spaces

from semi_reward import SEMI


def _batch(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    return {"image": rng.integers(0, 256, (n, 64, 64, 3), dtype=np.uint8),
            "audio": rng.uniform(-1, 1, (n, 1024)).astype(np.float32)}


def _time(fn, repeats: int) -> float:
    fn()
    samples = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t)
    return statistics.median(samples) * 1000.0


def main() -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--envs", type=int, nargs="+", default=[1, 4, 8, 16])
    p.add_argument("--repeats", type=int, default=100)
    p.add_argument("--train-repeats", type=int, default=5)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--no-action", action="store_true", help="SEMI(P): perceptual incongruity only")
    p.add_argument("--lag-encoder", action="store_true")
    p.add_argument("--out", default=str(RESULTS / "semi_step.json"))
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    space = spaces.Dict({"image": spaces.Box(0, 255, (64, 64, 3), np.uint8),
                         "audio": spaces.Box(-1.0, 1.0, (1024,), np.float32)})
    semi = SEMI(space, spaces.Discrete(4), use_action=not args.no_action, lag_encoder=args.lag_encoder,
                learning_starts=10**9, seed=0)
    rng = np.random.default_rng(0)
    fill = _batch(rng, 512)
    semi.observe(fill, rng.integers(0, 4, 512), fill)
    train_ms = _time(lambda: semi.update(1), args.train_repeats)
    rows = []
    for b in args.envs:
        o = _batch(rng, b)
        a = rng.integers(0, 4, b)
        rows.append({"envs": b,
                     "score_ms": _time(lambda o=o, a=a: semi.score(o, a, o), args.repeats),
                     "observe_ms": _time(lambda o=o, a=a: semi.observe(o, a, o), args.repeats)})
    print(f"SEMI({'P' if args.no_action else 'PA'}) 64x64 RGB + 1024 audio, torch threads {args.threads}")
    print(f"{'envs':>5s} {'score ms':>9s} {'per obs':>8s} {'observe ms':>11s}")
    for r in rows:
        print(f"{r['envs']:5d} {r['score_ms']:9.2f} {r['score_ms'] / r['envs']:8.2f} {r['observe_ms']:11.2f}")
    print(f"training round (1 minibatch of {semi.batch_size}): {train_ms:.0f} ms "
          f"= {train_ms / semi.train_freq:.2f} ms per observed transition at train_freq={semi.train_freq}")
    result = {"benchmark": "semi_step", "config": vars(args), "rows": rows, "train_round_ms": train_ms,
              "batch_size": semi.batch_size, "train_freq": semi.train_freq,
              "machine": {"python": platform.python_version(), "torch": torch.__version__,
                          "processor": platform.processor() or platform.machine()}}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
