"""What one ``semi-explore`` run is: its configuration, its result, its folder, and how it stops.

Shared by the backends (:mod:`semi_gym.sb3_backend`, :mod:`semi_gym.rllib_backend`), the command
line (:mod:`semi_gym.explore`) and campaigns (:mod:`semi_gym.campaign`).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

__all__ = [
    "DEFAULT_ENV",
    "DEFAULT_REWARD",
    "NO_LEARNED_REWARD",
    "RUN_FILES",
    "RUN_FOLDERS",
    "ExploreConfig",
    "ExploreResult",
    "Interrupted",
    "StopOnSignal",
    "autocast_enabled",
    "check_out_dir",
    "make_echo",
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
    # a reward video of one episode of the trained agent at the end (semi_gym.reward_video)
    video: bool = False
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
        if self.video and (self.reward in NO_LEARNED_REWARD or self.backend != "sb3"):
            raise ValueError("--video draws the run's reward over an episode of its agent: it needs a learned "
                             "--reward and the SB3 backend. Fix: drop --video, or draw one later with semi-record "
                             "--reward <out>/reward.pt --agent <out>/agent.zip.")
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
    """What :func:`semi_gym.explore.run_explore` returns: per-iteration rows, files written, the agent and the reward."""

    rows: list[dict[str, float]]
    metric: str
    out_dir: Path
    files: dict[str, Path]
    model: Any = None
    reward: Any = None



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
        # a finished run: SB3's saves its agent last, RLlib's draws its curve after its last checkpoint
        if (out / ("agent.zip" if config.backend == "sb3" else "curve.png")).exists() and saved_path.exists():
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


class StopOnSignal:
    """While active, SIGINT/SIGTERM ask the run to checkpoint and stop at the next iteration boundary.

    A second signal restores the default handlers and stops the run at once (``KeyboardInterrupt``).
    """

    def __init__(self, echo: Any) -> None:
        self.echo = echo
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> StopOnSignal:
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



def autocast_enabled(config: ExploreConfig) -> bool:
    """``--autocast`` as a bool: ``auto`` is on where the device computes bf16 natively."""
    if config.autocast != "auto":
        return config.autocast == "on"
    from semi_reward.devices import bf16_native, resolve_device

    return bf16_native(resolve_device(config.device))



def make_echo(config: ExploreConfig) -> Any:
    """The run's ``echo(message)``: prints when ``config.verbose`` (through tqdm with a progress bar)."""

    def echo(message: str) -> None:
        if config.verbose:
            if config.progress:
                from tqdm.auto import tqdm

                tqdm.write(message)
            else:
                print(message, flush=True)

    return echo


