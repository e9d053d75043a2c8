"""``semi-explore``: train PPO (Stable-Baselines3) with an intrinsic reward and report exploration.

The main job of the project. It builds the env (``gym.make`` on a ``SEMI/`` id or any id), the
reward from a string spec (``"semi-pa"``, ``"semi-p"``, ``"icm"``, ``"rnd"``, ``"disagreement"``,
``"semi-pa+disagreement"``, ``"0.5*icm+semi-p"``, ...; ``"none"``: PPO on the env's reward alone;
``"random"``: a uniform random policy, no training) through :func:`build_reward`, wraps the
vector env as ``VecIntrinsicReward(VecMonitor(DummyVecEnv))`` and trains PPO with
:class:`semi_reward.sb3.MultiModalExtractor` (per-modality encoders, modality dropout, Eq. 3) and
:class:`semi_reward.sb3.PolicySyncCallback` (the agent's lagged policy as SEMI's pi_r).

Per PPO iteration (one rollout of ``n_envs * n_steps`` steps) it reports the exploration metric:

* ``interaction_rate`` for envs that report ``info["interaction"]`` (the Fetch envs): episodes in
  which the robot touched the object at least once / episodes finished in the iteration (the
  paper's metric);
* ``extrinsic_return`` otherwise (games): the mean undiscounted return of the env's own reward over
  the episodes finished in the iteration (``VecMonitor`` sits below the reward wrapper, so this is
  the game score, whatever the agent is trained on);

and the mean of every reward component, the reward model's training metrics, and PPO's losses of
the previous update. Files written to ``--out``:

==================  ================================================================
``progress.csv``    one row per iteration (rewritten after every iteration)
``curve.png``       exploration metric and reward components against env steps
``agent.zip``       the SB3 PPO agent (``PPO.load``)
``reward.pt``       the reward model with its normalizer (``wrapper.save``)
``config.json``     the full configuration of the run
``sb3/``            SB3's own logs (``progress.csv``; TensorBoard with ``--tensorboard``)
``checkpoint/``     with ``--checkpoint-every N``, or on Ctrl-C / SIGTERM: the latest
                    checkpoint; ``--resume`` continues from it exactly (:mod:`semi_gym.checkpoint`)
==================  ================================================================

A folder that holds a run is never overwritten by accident: a new run into it needs
``--overwrite`` (or another ``--out``), ``--resume`` needs a checkpoint there, and resuming a run
that finished does nothing. On SIGINT or SIGTERM the run finishes its iteration, writes a
checkpoint and exits with 130 or 143 and one line naming ``--resume``; a second signal stops it at
once.

Run ``semi-explore --help`` for the options; with no arguments it runs the small default
(:data:`DEFAULT_ENV`, a few minutes on 2 CPU cores).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import sys
import time
from collections.abc import Sequence

import numpy as np

from semi_gym.cli import json_object
from semi_gym.envs import make_vec_env
from semi_gym.outputs import plot_curve, write_csv, write_text
from semi_gym.run_config import (
    DEFAULT_ENV,
    DEFAULT_REWARD,
    ExploreConfig,
    ExploreResult,
    Interrupted,
    check_out_dir,
    make_echo,
)

__all__ = ["BACKENDS", "DEFAULT_ENV", "DEFAULT_REWARD", "ExploreConfig", "build_parser", "main", "parse_args",
           "run_explore", "run_random_policy"]

#: ``--backend`` -> the module that runs it (its ``run(config) -> ExploreResult``)
BACKENDS = {"sb3": "semi_gym.sb3_backend", "rllib": "semi_gym.rllib_backend"}


def run_explore(config: ExploreConfig) -> ExploreResult:
    """Run ``config`` on its backend (``config.backend``: SB3's PPO, or RLlib's) and write the outputs.

    The backends are peers with one interface, ``run(config) -> ExploreResult``
    (:func:`semi_gym.sb3_backend.run`, :func:`semi_gym.rllib_backend.run`); ``reward="random"`` is
    the uniform random policy (:func:`run_random_policy`) on either.
    """
    config.validate()
    if config.backend != "rllib" and config.reward == "random":
        return run_random_policy(config)
    module = importlib.import_module(BACKENDS[config.backend])
    return module.run(config)


def run_random_policy(config: ExploreConfig) -> ExploreResult:
    """The paper's sanity check: actions drawn uniformly from the action space, no learning.

    Steps ``config.n_envs`` envs for ``config.steps`` steps and writes the same ``progress.csv``
    rows as a PPO run (one row per ``n_envs * n_steps`` steps). It is cheap, so it does not
    checkpoint: a rerun starts afresh and gives the same rows.
    """
    from semi_gym.callbacks import EpisodeTally, exploration_line

    echo = make_echo(config)
    venv = make_vec_env(config.env, config.n_envs, seed=config.seed, env_kwargs=config.env_kwargs, vec=config.vec)
    out = config.out_dir()
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "config.json", json.dumps(dataclasses.asdict(config), indent=2) + "\n")
    venv.action_space.seed(config.seed)
    tally = EpisodeTally(venv.num_envs)
    rows: list[dict[str, float]] = []
    t0 = time.perf_counter()
    echo(f"semi-explore: uniform random policy on {config.env} for {config.steps} steps; output {out}/")
    venv.reset()
    steps = 0
    while steps < config.steps:
        for _ in range(config.n_steps):
            actions = np.stack([venv.action_space.sample() for _ in range(venv.num_envs)])
            _, _, dones, infos = venv.step(actions)
            tally.update(infos, dones)
        steps += venv.num_envs * config.n_steps
        rows.append(tally.pop_row(len(rows) + 1, steps, time.perf_counter() - t0))
        write_csv(out / "progress.csv", rows)
        echo(exploration_line(rows[-1], tally.metric))
    venv.close()
    files = {"csv": out / "progress.csv", "png": out / "curve.png", "config": out / "config.json"}
    plot_curve(rows, tally.metric, files["png"], title=f"{config.env} - random policy")
    return ExploreResult(rows=rows, metric=tally.metric, out_dir=out, files=files)



# -- CLI -------------------------------------------------------------------------------------


def _modalities(text: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for part in text.split(","):
        key, sep, kind = part.partition("=")
        if not sep or not key or not kind:
            raise argparse.ArgumentTypeError(f"expected key=kind pairs separated by commas, e.g. 'rgb=image,depth=depth'; got {text!r}")
        out[key.strip()] = kind.strip()
    return out


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows ``(default: ...)`` only where a default says something (not for on/off switches or None)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.default is None or isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction,
                                                          argparse._StoreConstAction)):
            return action.help or ""
        if isinstance(action.default, dict) and not action.default:
            return action.help or ""
        return super()._get_help_string(action)


def build_parser() -> argparse.ArgumentParser:
    """The ``semi-explore`` argument parser."""
    d = ExploreConfig()
    p = argparse.ArgumentParser(
        prog="semi-explore",
        description="Train PPO (Stable-Baselines3) with an intrinsic reward on a multisensory env; report the "
        "exploration metric and every reward component per iteration; write CSV, PNG, agent and reward model.",
        formatter_class=_HelpFormatter,
    )
    p.add_argument("--env", default=d.env, help="Gymnasium env id (SEMI/... or any Dict-observation env)")
    p.add_argument("--reward", default=d.reward, help="reward spec, e.g. semi-pa, semi-p, icm, rnd, disagreement, "
                   "'semi-pa+disagreement'; 'none' (PPO on --extrinsic-coef x the env's reward only) or 'random' "
                   "(a uniform random policy)")
    p.add_argument("--steps", type=int, default=d.steps, help="total environment steps (all envs)")
    p.add_argument("--n-envs", type=int, default=d.n_envs, help="envs stepping together (SB3 VecEnv)")
    p.add_argument("--n-steps", type=int, default=d.n_steps, help="PPO rollout length per env (one iteration = n_envs*n_steps)")
    p.add_argument("--batch-size", type=int, default=d.batch_size, help="PPO minibatch size (capped at one rollout)")
    p.add_argument("--n-epochs", type=int, default=d.n_epochs, help="PPO epochs per rollout")
    p.add_argument("--lr", dest="learning_rate", type=float, default=d.learning_rate, help="PPO learning rate")
    p.add_argument("--gamma", type=float, default=d.gamma, help="discount of PPO and of the reward normalizer")
    p.add_argument("--ent-coef", type=float, default=d.ent_coef, help="PPO entropy bonus")
    p.add_argument("--normalize-advantage", action="store_true",
                   help="PPO divides each minibatch's advantages by their std (default off: on a flat reward that "
                   "turns value noise into full-size policy steps; the intrinsic reward is normalized already)")
    p.add_argument("--policy-std", type=float, default=d.policy_std,
                   help="initial std of a Gaussian policy (default 1/sqrt(3): the uniform random policy's)")
    p.add_argument("--sde-sample-freq", type=int, default=d.sde_sample_freq,
                   help="continuous actions: explore with SB3's gSDE, the noise redrawn every N steps (0: a Gaussian "
                   "drawn anew every step)")
    p.add_argument("--no-bounded-mean", dest="bounded_mean", action="store_false",
                   help="let a Gaussian policy's mean pass the action bounds (default: tanh keeps it inside, "
                   "semi_gym.policies.BoundedMeanPolicy; past a bound every sample clips to the same action)")
    p.add_argument("--score-per", choices=("rollout", "step"), default=d.score_per,
                   help="when the reward scores PPO's transitions: all of a rollout at its end (the same rewards, "
                   "in large batches) or every vector step as it happens")
    p.add_argument("--autocast", choices=("auto", "on", "off"), default=d.autocast,
                   help="bfloat16 encoders for the reward and the policy (auto: where the CPU has AVX512-BF16/AMX "
                   "or the GPU bf16; emulated bf16 elsewhere is slower than fp32)")
    p.add_argument("--intrinsic-coef", type=float, default=d.intrinsic_coef,
                   help="weight of the normalized intrinsic reward (>= 0)")
    p.add_argument("--extrinsic-coef", type=float, default=d.extrinsic_coef,
                   help="beta of Eq. 6, the weight of the env's reward; 0 = intrinsic only (the paper's main setting)")
    p.add_argument("--feature-dim", type=int, default=d.feature_dim, help="feature size of the agent's and the reward's encoders")
    p.add_argument("--modality-dropout", type=float, default=d.modality_dropout,
                   help="probability of dropping a modality in the agent's fusion (Eq. 3), in [0, 1]")
    p.add_argument("--sync-every", type=int, default=None, help="steps between copies of the agent's policy into SEMI's pi_r (default: the reward's own)")
    p.add_argument("--no-policy-sync", dest="policy_sync", action="store_false",
                   help="let SEMI imitate the agent with its own policy head instead of using the agent's policy as pi_r "
                   "(default: the agent's policy is pi_r)")
    p.add_argument("--env-kwargs", type=json_object, default={}, help="JSON object passed to gym.make, e.g. '{\"image_size\": 84}'")
    p.add_argument("--reward-kwargs", type=json_object, default={}, help="JSON object passed to the reward, e.g. '{\"batch_size\": 128}'")
    p.add_argument("--modalities", type=_modalities, default=None, help="override the env's modalities, e.g. rgb=image,depth=depth")
    p.add_argument("--vec", choices=("dummy", "subproc"), default=d.vec, help="SB3 vector env type")
    p.add_argument("--backend", choices=("sb3", "rllib"), default=d.backend,
                   help="training engine: Stable-Baselines3 PPO in this process, or Ray RLlib PPO on env runners")
    p.add_argument("--ray-address", default=None,
                   help="--backend rllib: join a running Ray cluster ('auto' or HOST:PORT, as `ray start --head` prints; "
                   "default: $RAY_ADDRESS, else a local instance on loopback)")
    p.add_argument("--num-env-runners", type=int, default=d.num_env_runners,
                   help="RLlib env-runner processes (--backend rllib; 0 = step the envs in the driver)")
    p.add_argument("--num-envs-per-runner", type=int, default=None,
                   help="envs per RLlib env runner (--backend rllib; default --n-envs / max(1, --num-env-runners))")
    p.add_argument("--seed", type=int, default=d.seed, help="seed of the envs, the agent and the reward")
    p.add_argument("--device", default=d.device, help="torch device of the agent and the reward: cpu, cuda or auto")
    p.add_argument("--threads", type=int, default=d.threads,
                   help="torch threads in this process (1 avoids oversubscription with envs on the same cores)")
    p.add_argument("--checkpoint-every", type=int, default=d.checkpoint_every,
                   help="write a checkpoint every N iterations into <out>/checkpoint (0: none)")
    p.add_argument("--video", action="store_true",
                   help="at the end, write <out>/reward_video.mp4: an episode of the trained agent above its reward's "
                   "components (needs ffmpeg)")
    p.add_argument("--resume", action="store_true",
                   help="continue from <out>/checkpoint when there is one (the run finishes as it would have uninterrupted)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the run in --out (its outputs and checkpoint); without it a folder holding a run is refused")
    p.add_argument("--out", default=None, help="output folder (default runs/<env>_<reward>_s<seed>)")
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar (default: a tqdm bar)")
    p.add_argument("--tensorboard", action="store_true", help="also write TensorBoard logs to <out>/sb3 (needs the tensorboard package)")
    p.add_argument("--quiet", dest="verbose", action="store_const", const=0, default=d.verbose,
                   help="print nothing but errors (default: one line per iteration)")
    return p


def parse_args(argv: Sequence[str] | None = None) -> ExploreConfig:
    """Parse command-line arguments into an :class:`ExploreConfig`."""
    ns = build_parser().parse_args(argv)
    return ExploreConfig(**vars(ns))


def main(argv: Sequence[str] | None = None) -> int:
    """One run of ``semi-explore`` (:mod:`semi_gym.commands` dispatches ``semi-explore campaign`` elsewhere)."""
    config = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        finished = check_out_dir(config)
        if finished:
            print(f"semi-explore: {config.out_dir()}/ holds a finished run: nothing to resume.")
            return 0
        run_explore(config)
    except (ValueError, ImportError) as exc:
        print(f"semi-explore: error: {exc}", file=sys.stderr)
        return 2
    except Interrupted as stop:
        print(f"semi-explore: {stop}", file=sys.stderr)
        return 128 + stop.signum
    except KeyboardInterrupt:
        print("semi-explore: interrupted before a checkpoint could be written; nothing to resume from this stop.",
              file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
