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
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from semi_gym.cli import json_object
from semi_gym.envs import _env_metadata, make_vec_env
from semi_gym.outputs import curve_figure, plot_curve, replaced, write_csv, write_text

__all__ = [
    "DEFAULT_ENV",
    "DEFAULT_REWARD",
    "ExploreConfig",
    "ExploreResult",
    "Interrupted",
    "build_reward",
    "check_out_dir",
    "curve_figure",
    "make_vec_env",
    "main",
    "parse_args",
    "plot_curve",
    "run_explore",
]

#: Small default env: the paper's Fetch setting (64x64 RGB + depth), a few minutes on 2 cores.
#: (Not an arcade game: in Paddle nearly every step is silent, so the alignment of image and sound
#: has almost nothing to learn from in a few thousand steps.)
DEFAULT_ENV = "SEMI/FetchPush-RGBD-v0"
DEFAULT_REWARD = "semi-pa"
#: ``--reward`` values without a reward model: ``random`` (a uniform random policy, no training)
#: and ``none`` (PPO on ``extrinsic_coef`` x the env's reward only; with 0, PPO on no reward at all).
NO_LEARNED_REWARD = ("random", "none")


@dataclasses.dataclass
class ExploreConfig:
    """Everything one ``semi-explore`` run needs (the CLI flags, one to one)."""

    env: str = DEFAULT_ENV
    reward: str = DEFAULT_REWARD
    steps: int = 4096
    n_envs: int = 4
    n_steps: int = 128
    batch_size: int = 256
    n_epochs: int = 4
    learning_rate: float = 3e-4
    gamma: float = 0.99
    # PPO on no reward is the control of every exploration experiment, so it must stay the random
    # policy it starts as: the critic starts at exactly 0 (zero_value_head), advantages are not
    # normalized per minibatch (that would blow any residual value noise up to full-size policy
    # steps), no entropy bonus (it would widen the policy with nothing to learn), and the Gaussian
    # starts with the uniform random policy's std, 1/sqrt(3). Its mean stays inside the bounds
    # (semi_gym.policies): past a bound every sample clips alike and the axis is stuck at the wall.
    ent_coef: float = 0.0
    normalize_advantage: bool = False
    policy_std: float = 1.0 / math.sqrt(3.0)
    bounded_mean: bool = True
    # generalized state-dependent exploration (SB3's gSDE): the noise a function of the state,
    # redrawn every sde_sample_freq steps (0: off)
    sde_sample_freq: int = 0
    # the reward scores a whole rollout at its end (semi_reward.sb3.RolloutIntrinsicReward): the
    # same rewards as step by step, in batches of hundreds instead of n_envs
    score_per: str = "rollout"
    # bfloat16 encoders (reward and policy): "auto" = where the device computes bf16 natively
    autocast: str = "auto"
    intrinsic_coef: float = 1.0
    extrinsic_coef: float = 0.0
    feature_dim: int = 128
    modality_dropout: float = 0.25
    sync_every: int | None = None
    policy_sync: bool = True
    env_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    reward_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    modalities: dict[str, str] | None = None
    vec: str = "dummy"
    backend: str = "sb3"
    ray_address: str | None = None
    num_env_runners: int = 1
    num_envs_per_runner: int | None = None
    seed: int = 0
    device: str = "cpu"
    out: str | None = None
    progress: bool = True
    tensorboard: bool = False
    verbose: int = 1
    threads: int = 1
    checkpoint_every: int = 0
    resume: bool = False
    overwrite: bool = False

    def validate(self) -> None:
        """Raise ``ValueError`` naming the bad option and the fix."""
        positive = ("steps", "n_envs", "n_steps", "batch_size", "n_epochs", "feature_dim", "threads")
        for name in positive:
            if int(getattr(self, name)) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be a positive integer, got {getattr(self, name)}.")
        if self.backend not in ("sb3", "rllib"):
            raise ValueError(f"--backend must be 'sb3' or 'rllib', got {self.backend!r}.")
        if self.ray_address is not None and self.backend != "rllib":
            raise ValueError("--ray-address joins a Ray cluster for --backend rllib; add --backend rllib, "
                             "or drop --ray-address to train with SB3 in this process.")
        if self.num_env_runners < 0 or (self.num_envs_per_runner is not None and self.num_envs_per_runner < 1):
            raise ValueError("--num-env-runners must be >= 0 and --num-envs-per-runner >= 1.")
        if self.vec not in ("dummy", "subproc"):
            raise ValueError(f"--vec must be 'dummy' or 'subproc', got {self.vec!r}.")
        if self.sde_sample_freq < 0:
            raise ValueError(f"--sde-sample-freq must be >= 0 (0: off), got {self.sde_sample_freq}.")
        if self.sde_sample_freq and self.backend != "sb3":
            raise ValueError("--sde-sample-freq is SB3's gSDE; drop it with --backend rllib.")
        if self.autocast not in ("auto", "on", "off"):
            raise ValueError(f"--autocast must be 'auto', 'on' or 'off', got {self.autocast!r}.")
        if self.score_per not in ("rollout", "step"):
            raise ValueError(f"--score-per must be 'rollout' or 'step', got {self.score_per!r}.")
        if not (math.isfinite(self.policy_std) and self.policy_std > 0):
            raise ValueError(f"--policy-std must be a positive number, got {self.policy_std}.")
        for name in ("intrinsic_coef", "extrinsic_coef", "learning_rate", "gamma", "ent_coef"):
            if not math.isfinite(float(getattr(self, name))):
                raise ValueError(f"--{name.replace('_', '-')} must be a finite number, got {getattr(self, name)}.")
        if self.intrinsic_coef < 0 or self.extrinsic_coef < 0:
            raise ValueError("--intrinsic-coef and --extrinsic-coef must be >= 0 (0 switches a term off).")
        if self.checkpoint_every < 0:
            raise ValueError(f"--checkpoint-every must be >= 0 iterations (0: none), got {self.checkpoint_every}.")
        if self.intrinsic_coef == 0 and self.extrinsic_coef == 0 and self.reward not in NO_LEARNED_REWARD:
            raise ValueError(
                "--intrinsic-coef 0 and --extrinsic-coef 0: the agent would train on a reward of 0 at every step. "
                "Fix: set --intrinsic-coef > 0 (exploration) or --extrinsic-coef > 0 (the env's reward)."
            )
        if self.sync_every is not None and self.sync_every < 1:
            raise ValueError(f"--sync-every must be a positive number of steps, got {self.sync_every}.")
        if self.steps < self.n_envs * self.n_steps:
            raise ValueError(
                f"--steps {self.steps} is less than one PPO iteration ({self.n_envs} envs x {self.n_steps} steps); "
                "raise --steps or lower --n-envs/--n-steps."
            )
        if not 0.0 <= self.modality_dropout <= 1.0:
            raise ValueError(f"--modality-dropout must be in [0, 1], got {self.modality_dropout}.")
        if self.tensorboard:
            import importlib.util

            if importlib.util.find_spec("tensorboard") is None:
                raise ValueError("--tensorboard needs the tensorboard package: pip install tensorboard.")

    def out_dir(self) -> Path:
        """The output folder: ``--out`` or ``runs/<env>_<reward>_s<seed>``."""
        if self.out:
            return Path(self.out)
        env = self.env.split(":")[-1].replace("/", "-")
        reward = "".join(c if c.isalnum() or c in "-_." else "_" for c in self.reward)
        return Path("runs") / f"{env}_{reward}_s{self.seed}"


@dataclasses.dataclass
class ExploreResult:
    """What :func:`run_explore` returns: per-iteration rows, files written, the agent and the reward."""

    rows: list[dict[str, float]]
    metric: str
    out_dir: Path
    files: dict[str, Path]
    model: Any = None
    reward: Any = None


# -- the two switch points: reward construction and the SB3 wrapper --------------------------


def build_reward(spec: str, observation_space: Any, action_space: Any, **kwargs: Any) -> Any:
    """Build an ``IntrinsicReward`` from a string spec (``semi_reward.make_reward``).

    Args:
        spec: e.g. ``"semi-pa"``, ``"semi-p"``, ``"icm"``, ``"rnd"``, ``"semi-pa+disagreement"``.
        observation_space: the env's ``Dict`` observation space.
        action_space: the env's action space.
        **kwargs: forwarded (``modalities``, ``metadata``, ``feature_dim``, ``seed``, ``device``...).
    """
    from semi_reward import make_reward

    return make_reward(spec, observation_space, action_space, **kwargs)


def wrap_reward(venv: Any, reward: Any, *, intrinsic_coef: float, extrinsic_coef: float, gamma: float,
                score_per: str = "rollout") -> Any:
    """Wrap an SB3 VecEnv so that it returns the (mixed) intrinsic reward and trains it online:
    scored at the end of each rollout (``score_per="rollout"``, with ``ScoreRolloutCallback``) or
    at every step."""
    from semi_reward.sb3 import RolloutIntrinsicReward, VecIntrinsicReward

    cls = RolloutIntrinsicReward if score_per == "rollout" else VecIntrinsicReward
    return cls(venv, reward, intrinsic_coef=intrinsic_coef, extrinsic_coef=extrinsic_coef, gamma=gamma)


# -- the output folder and interruptions ---------------------------------------------------

#: The files a run writes into its folder (``--overwrite`` removes these, and nothing else).
RUN_FILES = ("progress.csv", "curve.png", "agent.zip", "reward.pt", "config.json")
RUN_FOLDERS = ("sb3", "checkpoint", "checkpoint.tmp", "checkpoint.old")


def check_out_dir(config: ExploreConfig) -> bool:
    """Check that ``config`` may write into its folder; ``True`` if ``--resume`` finds a finished run there.

    Raises:
        ValueError: ``--resume`` without a checkpoint, or a new run into a folder that holds one
            (without ``--overwrite``); the message names the options that differ and the fix.
    """
    from semi_gym.checkpoint import checkpoint_dir, checkpoint_folder, differing_options

    out = config.out_dir()
    saved_path = out / "config.json"
    if config.resume:
        if (out / "agent.zip").exists() and saved_path.exists():
            return True
        if checkpoint_folder(out) is None:  # its options are checked when the run loads it
            raise ValueError(f"--resume: {checkpoint_dir(out)} holds no checkpoint, so there is nothing to resume. "
                             "Fix: drop --resume to start the run (with --overwrite if the folder holds one), "
                             "or pass the --out of the run to resume.")
        return False
    if not saved_path.exists():
        return False
    if not config.overwrite:
        saved = json.loads(saved_path.read_text())
        diff = differing_options(saved, dataclasses.asdict(config))
        differs = (f"; its options differ from these in {', '.join(f'{k} ({saved.get(k)!r} there)' for k in diff[:5])}"
                   if diff else "")
        raise ValueError(f"{out}/ holds a run already{differs}. Fix: --resume to continue it, --overwrite to replace "
                         "it, or another --out.")
    import shutil

    for name in RUN_FILES:
        (out / name).unlink(missing_ok=True)
    for name in RUN_FOLDERS:
        shutil.rmtree(out / name, ignore_errors=True)
    return False


class Interrupted(Exception):
    """A run stopped by SIGINT or SIGTERM after writing its checkpoint."""

    def __init__(self, signum: int, message: str) -> None:
        super().__init__(message)
        self.signum = signum


class _StopOnSignal:
    """While active, SIGINT/SIGTERM ask the run to checkpoint and stop at the next iteration boundary.

    A second signal restores the default handlers and stops the run at once (``KeyboardInterrupt``).
    """

    def __init__(self, echo: Any) -> None:
        self.echo = echo
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> _StopOnSignal:
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, frame: Any) -> None:
        if self.signum is not None:
            self.__exit__()
            raise KeyboardInterrupt
        self.signum = signum
        self.echo("semi-explore: stopping: a checkpoint at the end of this iteration (signal again to stop at once)")

    def __exit__(self, *exc: object) -> None:
        import signal

        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous = {}


# -- the run ---------------------------------------------------------------------------------


def run_explore(config: ExploreConfig) -> ExploreResult:
    """Train PPO with ``config.reward`` on ``config.env`` and write the outputs (see module doc).

    With ``config.checkpoint_every = k`` a checkpoint is written every ``k`` iterations
    (:mod:`semi_gym.checkpoint`); with ``config.resume`` a run whose folder holds one continues
    from it and finishes exactly as the uninterrupted run would have.
    """
    config.validate()
    if config.backend == "rllib":
        from semi_gym.rllib_backend import run_rllib

        return run_rllib(config)
    if config.reward == "random":
        return run_random_policy(config)
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.logger import configure

    from semi_gym.callbacks import ExplorationCallback, ProgressBarCallback
    from semi_gym.checkpoint import (
        CheckpointCallback,
        load_checkpoint,
        replay,
        restore_agent,
        save_checkpoint,
    )
    from semi_gym.policies import BoundedMeanPolicy
    from semi_gym.vec_wrappers import ActionRecorder
    from semi_reward.sb3.callbacks import PolicySyncCallback, RewardLoggerCallback
    from semi_reward.sb3.extractor import multimodal_policy_kwargs
    from semi_reward.sb3.rollout import ScoreRolloutCallback

    torch.set_num_threads(config.threads)
    echo = _echo(config)
    out = config.out_dir()
    settings = dataclasses.asdict(config)
    resumed = load_checkpoint(out, settings) if config.resume else None

    venv = make_vec_env(config.env, config.n_envs, seed=config.seed, env_kwargs=config.env_kwargs, vec=config.vec)
    recorder = ActionRecorder(venv)
    try:
        wrapped, reward, modalities = _build_reward_env(config, recorder)
        if resumed is not None:
            echo(f"semi-explore: resuming {out}/ at {resumed['num_timesteps']} steps (replaying "
                 f"{len(resumed['actions'])} recorded env steps)")
            replay(wrapped, recorder, resumed)
    except BaseException:
        venv.close()
        raise
    # only now, with env and reward built, is anything written
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "config.json", json.dumps(settings, indent=2) + "\n")

    rollout = config.n_envs * config.n_steps
    model = PPO(
        BoundedMeanPolicy if config.bounded_mean else "MultiInputPolicy",
        wrapped,
        n_steps=config.n_steps,
        batch_size=min(config.batch_size, rollout),
        n_epochs=config.n_epochs,
        learning_rate=config.learning_rate,
        gamma=config.gamma,
        ent_coef=config.ent_coef,
        normalize_advantage=config.normalize_advantage,
        use_sde=config.sde_sample_freq > 0,
        sde_sample_freq=config.sde_sample_freq if config.sde_sample_freq > 0 else -1,
        policy_kwargs={**multimodal_policy_kwargs(modalities, feature_dim=config.feature_dim,
                                                  modality_dropout=config.modality_dropout, autocast=_autocast(config)),
                       "log_std_init": math.log(config.policy_std)},
        seed=config.seed,
        device=config.device,
        verbose=0,
    )
    zero_value_head(model)
    if resumed is not None:
        restore_agent(model, resumed)
    formats = ["csv"] + (["tensorboard"] if config.tensorboard else [])
    model.set_logger(configure(str(out / "sb3"), formats))

    reward_logger = RewardLoggerCallback() if reward is not None else None
    exploration = ExplorationCallback(reward_logger, lambda rows: write_csv(out / "progress.csv", rows), echo)
    if resumed is not None:
        exploration.restore(resumed["exploration"])
    scorer = ScoreRolloutCallback(wrapped) if getattr(wrapped, "deferred", False) else None
    callbacks: list[Any] = [c for c in (scorer, reward_logger, exploration) if c is not None]
    sync = None
    if config.policy_sync and reward is not None and any(
            callable(getattr(t, "set_policy", None)) for _, _, t in reward.terms()):
        sync = PolicySyncCallback(sync_every=config.sync_every, reward=reward)
        callbacks.append(sync)
    stop = _StopOnSignal(echo)
    checkpoints = CheckpointCallback(
        config.checkpoint_every, exploration=exploration, resumed=resumed, sync=sync,
        stop_requested=lambda: stop.signum is not None,
        save=lambda: save_checkpoint(out, model=model, env=wrapped if reward is not None else None,
                                     recorder=recorder, exploration=exploration, sync=sync, config=settings))
    callbacks.append(checkpoints)
    if config.progress:
        callbacks.append(ProgressBarCallback(config.steps, initial=model.num_timesteps))

    echo(f"semi-explore: PPO on {config.env} with reward {config.reward!r} for {config.steps} steps "
         f"({config.n_envs} envs x {config.n_steps} steps per iteration); modalities {modalities}; output {out}/")
    with stop:
        model.learn(total_timesteps=config.steps - model.num_timesteps, callback=CallbackList(callbacks),
                    reset_num_timesteps=resumed is None)
    if checkpoints.stopped:
        wrapped.close()
        import signal

        name = signal.Signals(stop.signum).name
        raise Interrupted(int(stop.signum), f"{name} at {model.num_timesteps} steps: checkpoint written to "
                          f"{out}/checkpoint. Resume: the same command with --resume.")

    files = {"csv": out / "progress.csv", "png": out / "curve.png", "agent": out / "agent.zip",
             "config": out / "config.json"}
    rows = exploration.rows
    plot_curve(rows, exploration.metric, files["png"], title=f"{config.env} - {config.reward}")
    with replaced(files["agent"]) as tmp:
        model.save(tmp)
    if reward is not None:
        files["reward"] = out / "reward.pt"
        wrapped.save(files["reward"])
    wrapped.close()
    echo(f"wrote {', '.join(str(p) for p in files.values())}")
    return ExploreResult(rows=rows, metric=exploration.metric, out_dir=out, files=files, model=model, reward=reward)


def zero_value_head(model: Any) -> None:
    """Start the value estimate at exactly 0 (the last layer of the critic zeroed).

    On a reward of 0 (PPO on no reward, the control of every exploration experiment) the value
    targets are then 0, so every advantage is exactly 0 and the policy never moves: it stays the
    random policy it starts as. With SB3's default initialisation the critic's first, random
    estimates made advantages that correlate with where the actions lead, and PPO (with Adam's
    scale-free steps) climbed that noise to a wall of the workspace, whether or not advantages
    were normalized and features shared. On a real reward the zeroed layer learns as any other.
    """
    import torch

    with torch.no_grad():
        model.policy.value_net.weight.zero_()
        model.policy.value_net.bias.zero_()


def run_random_policy(config: ExploreConfig) -> ExploreResult:
    """The paper's sanity check: actions drawn uniformly from the action space, no learning.

    Steps ``config.n_envs`` envs for ``config.steps`` steps and writes the same ``progress.csv``
    rows as a PPO run (one row per ``n_envs * n_steps`` steps). It is cheap, so it does not
    checkpoint: a rerun starts afresh and gives the same rows.
    """
    from semi_gym.callbacks import EpisodeTally, exploration_line

    echo = _echo(config)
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


def _build_reward_env(config: ExploreConfig, venv: Any) -> tuple[Any, Any, dict[str, str]]:
    """The reward and the wrapped venv; a bad env or ``--reward-kwargs`` is a ``ValueError`` naming the fix."""
    from gymnasium import spaces

    from semi_reward.modalities import resolve_modalities

    if not isinstance(venv.observation_space, spaces.Dict):
        raise ValueError(
            f"{config.env} has a {type(venv.observation_space).__name__} observation space; semi-explore needs "
            "a Dict of modalities (e.g. image and audio). Fix: pass --env with a SEMI/ id (e.g. "
            "SEMI/Paddle-AV-v0 or SEMI/FetchPush-RGBD-v0), or wrap a pixel env into a Dict env of your own."
        )
    metadata = _env_metadata(venv)
    modalities = resolve_modalities(venv.observation_space, modalities=config.modalities, metadata=metadata)
    if config.reward == "none":
        from semi_gym.vec_wrappers import ScaledReward

        return ScaledReward(venv, config.extrinsic_coef), None, modalities
    reward_kwargs = {"modalities": modalities, "feature_dim": config.feature_dim, "seed": config.seed,
                     "device": config.device, "autocast": _autocast(config), **config.reward_kwargs}
    try:
        reward = build_reward(config.reward, venv.observation_space, venv.action_space, **reward_kwargs)
    except TypeError as exc:
        raise ValueError(f"--reward-kwargs {json.dumps(config.reward_kwargs)}: {exc}") from exc
    wrapped = wrap_reward(venv, reward, intrinsic_coef=config.intrinsic_coef,
                          extrinsic_coef=config.extrinsic_coef, gamma=config.gamma, score_per=config.score_per)
    return wrapped, reward, modalities


def _autocast(config: ExploreConfig) -> bool:
    """``--autocast`` as a bool: ``auto`` is on where the device computes bf16 natively."""
    if config.autocast != "auto":
        return config.autocast == "on"
    from semi_reward.base import bf16_native, resolve_device

    return bf16_native(resolve_device(config.device))


def _echo(config: ExploreConfig) -> Any:
    def echo(message: str) -> None:
        if config.verbose:
            if config.progress:
                from tqdm.auto import tqdm

                tqdm.write(message)
            else:
                print(message, flush=True)

    return echo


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
    """Entry point of ``semi-explore`` and ``python -m semi_gym`` (``semi-explore campaign FILE``: a campaign)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["campaign"]:
        from semi_gym.campaign import main as campaign_main

        return campaign_main(argv[1:])
    config = parse_args(argv)
    try:
        finished = check_out_dir(config)
        if finished:
            print(f"semi-explore: {config.out_dir()}/ holds a finished run: nothing to resume "
                  f"(its agent is {config.out_dir() / 'agent.zip'}).")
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
