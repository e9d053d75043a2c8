"""What the Fetch scenes' contact sound hears: where it sounds, where it is silent, and a push to watch.

On ``SEMI/FetchPush-RGBDA-v0`` at its defaults (motor hum off), ``--episodes`` episodes, every other
one the reward probe's scripted reach into the block, the others uniform random actions:

* the share of **touching steps** (``info["interaction"]``) whose audio is sounded (any sample != 0);
* the share of **untouchable steps** that are silent: the gripper 10 cm or more from the block (3-D)
  and 6 cm above it, the block still (moved < 1 mm in the step). Where a push dropped the block to
  the floor, "above it" is taken from the block's height on the table, since the fingers can still
  scrape the table; the literal reading is reported beside;
* what sounds otherwise: the share of sounded steps without a touch (the fingers on the table, the
  block sliding or falling).

Then a scripted push from ``reset(seed=0)`` (14 steps of the reach, then the gripper lifts away) is recorded with its sound (``push.mp4``, ffmpeg; GIF +
WAV without it) and drawn as a strip: frames, waveform and spectrogram with the touching steps
marked (``push.png``). Writes ``benchmarks/results/fetch_sound/`` (``summary.json``, ``summary.md``).

    python benchmarks/fetch_sound.py [--episodes 200]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from _report import RESULTS  # benchmarks/_report.py: run as scripts

OUT = RESULTS / "fetch_sound"
ENV = "SEMI/FetchPush-RGBDA-v0"
BLOCK_ON_TABLE_Z = 0.425  # the block's centre resting on the table (m)
PUSH_STEPS = 14  # the recorded push: scripted steps before the gripper lifts away


def rates(episodes: int) -> dict:
    import gymnasium as gym

    import semi_envs  # noqa: F401
    from semi_gym.probe import fetch_scripted_action

    env = gym.make(ENV)
    base = env.unwrapped
    rng = np.random.default_rng(0)
    d = base.sim.data
    rows = []
    for ep in range(episodes):
        env.reset(seed=ep)
        env.action_space.seed(ep)
        scripted, phase = ep % 2 == 0, rng.normal(0.0, 0.02, 3)
        done = False
        while not done:
            act = fetch_scripted_action(env, rng, phase) if scripted else env.action_space.sample()
            before = d.xpos[base._object_bodies[0]].copy()
            obs, _, term, trunc, info = env.step(act)
            done = term or trunc
            grip, obj = d.site_xpos[base._grip_site], d.xpos[base._object_bodies[0]]
            away, still = np.linalg.norm(grip - obj) >= 0.10, np.linalg.norm(obj - before) < 1e-3
            rows.append((np.abs(obs["audio"]).max() > 0, info["interaction"],
                         away and still and grip[2] >= max(obj[2], BLOCK_ON_TABLE_Z) + 0.06,
                         away and still and grip[2] >= obj[2] + 0.06, scripted))
    env.close()
    sounded, touch, untouchable, literal, scripted = (np.array(c) for c in zip(*rows, strict=True))
    return {
        "env": ENV, "episodes": episodes, "steps": len(rows),
        "touching_steps": int(touch.sum()), "touching_sounded": float(sounded[touch].mean()),
        "untouchable_steps": int(untouchable.sum()), "untouchable_silent": float((~sounded[untouchable]).mean()),
        "untouchable_literal_steps": int(literal.sum()),
        "untouchable_literal_silent": float((~sounded[literal]).mean()),
        "sounded_share": float(sounded.mean()),
        "sounded_without_touch_share_of_sounded": float((sounded & ~touch).sum() / max(1, sounded.sum())),
        "sounded_share_random_episodes": float(sounded[~scripted].mean()),
        "sounded_share_scripted_episodes": float(sounded[scripted].mean()),
    }


def record_push(out: Path) -> dict:
    import gymnasium as gym
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import semi_envs  # noqa: F401
    from semi_envs.recording import record_episode, rollout
    from semi_gym.probe import fetch_scripted_action

    def scripted_policy(env):  # the probe's reach into the block for 14 steps, then lift and hold
        rng, phase, t = np.random.default_rng(0), np.zeros(3), [0]

        def act(_obs):
            t[0] += 1
            if t[0] <= PUSH_STEPS:
                return fetch_scripted_action(env, rng, phase)
            return np.array([0.0, 0.0, 1.0 if t[0] <= PUSH_STEPS + 3 else 0.0, 0.0], np.float32)

        return act

    env = gym.make(ENV, render_mode="rgb_array", render_size=320, render_camera="external_camera_0")
    written = record_episode(env, out / "push", scripted_policy(env), max_steps=50, seed=0)
    episode = rollout(env, scripted_policy(env), max_steps=50, seed=0)
    env.close()
    touches = [t + 1 for t, i in enumerate(episode.infos) if i["interaction"]]
    sr, window = episode.sample_rate, episode.window
    fig = plt.figure(figsize=(10, 5.2))
    picks = [0, 4, 8, 12, 16, 30]
    for j, t in enumerate(picks):
        ax = fig.add_subplot(3, len(picks), j + 1)
        ax.imshow(episode.frames[t])
        ax.set_title(f"step {t}" + (" (touch)" if t in touches else ""), fontsize=8)
        ax.axis("off")
    wave = fig.add_subplot(3, 1, 2)
    time = np.arange(len(episode.audio)) / sr
    wave.plot(time, episode.audio, lw=0.4, color="k")
    for t in touches:
        wave.axvspan(t * window / sr, (t + 1) * window / sr, color="tab:red", alpha=0.15, lw=0)
    wave.set_ylabel("audio")
    wave.set_xlim(0, time[-1])
    wave.set_title(f"scripted push for {PUSH_STEPS} steps, then lift, reset(seed=0): the touching steps shaded",
                   fontsize=9)
    spec = fig.add_subplot(3, 1, 3)
    with np.errstate(divide="ignore"):  # silent stretches have no power
        spec.specgram(episode.audio, NFFT=256, Fs=sr, noverlap=192, cmap="magma", vmin=-160)
    spec.set_xlabel("time (s)")
    spec.set_ylabel("Hz")
    fig.tight_layout()
    fig.savefig(out / "push.png", dpi=110)
    plt.close(fig)
    return {"recording": {k: str(v) for k, v in written.items()},
            "touching_steps_of_the_push": touches}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=200)
    args = parser.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    result = {"command": f"python benchmarks/fetch_sound.py --episodes {args.episodes}",
              **rates(args.episodes), **record_push(OUT)}
    (OUT / "summary.json").write_text(json.dumps(result, indent=1) + "\n")
    lines = [f"# Contact sound on `{ENV}` (`{result['command']}`)", "",
             "| measure | steps | share |", "|---|---:|---:|",
             f"| touching steps that are sounded | {result['touching_steps']} | {result['touching_sounded']:.3f} |",
             f"| untouchable steps that are silent | {result['untouchable_steps']} | {result['untouchable_silent']:.3f} |",
             f"| the same, literal (block on the floor counted) | {result['untouchable_literal_steps']} | "
             f"{result['untouchable_literal_silent']:.3f} |",
             f"| sounded steps, all | {result['steps']} | {result['sounded_share']:.3f} |",
             f"| sounded steps, random / scripted episodes | | {result['sounded_share_random_episodes']:.3f} / "
             f"{result['sounded_share_scripted_episodes']:.3f} |",
             f"| sounded steps without a touch, of the sounded | | {result['sounded_without_touch_share_of_sounded']:.3f} |"]
    (OUT / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return result


if __name__ == "__main__":
    main()
