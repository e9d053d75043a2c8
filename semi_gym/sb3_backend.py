"""The Stable-Baselines3 backend of ``semi-explore``: PPO with the intrinsic reward as a VecEnv wrapper.

The vector env is ``VecIntrinsicReward(VecMonitor(DummyVecEnv))`` (or its rollout-scoring sibling,
:class:`semi_reward.sb3.RolloutIntrinsicReward`), and PPO's policy is
:class:`semi_reward.sb3.MultiModalExtractor` (per-modality encoders, modality dropout, Eq. 3) with
:class:`semi_reward.sb3.PolicySyncCallback` handing the agent's lagged policy to SEMI as pi_r.
Its peer is :mod:`semi_gym.rllib_backend`; both implement ``run(config) -> ExploreResult``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

from semi_gym.allocator import reuse_freed_memory
from semi_gym.envs import checked_make, env_metadata, make_vec_env
from semi_gym.outputs import plot_curve, replaced, write_csv, write_text
from semi_gym.run_config import (
    ExploreConfig,
    ExploreResult,
    Interrupted,
    StopOnSignal,
    autocast_enabled,
    make_echo,
)

__all__ = ["build_reward", "build_reward_env", "run", "wrap_reward", "zero_value_head"]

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




def run(config: ExploreConfig) -> ExploreResult:
    """Train SB3's PPO with ``config.reward`` on ``config.env`` and write the outputs (:mod:`semi_gym.explore`).

    With ``config.checkpoint_every = k`` a checkpoint is written every ``k`` iterations
    (:mod:`semi_gym.checkpoint`); with ``config.resume`` a run whose folder holds one continues
    from it and finishes exactly as the uninterrupted run would have.
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.logger import configure

    from semi_gym.callbacks import ExplorationCallback, ProgressBarCallback
    from semi_gym.checkpoint import (
        CheckpointCallback,
        load_checkpoint,
        restore_agent,
        restore_envs,
        save_checkpoint,
    )
    from semi_gym.policies import BoundedMeanPolicy
    from semi_gym.vec_wrappers import ActionRecorder
    from semi_reward.sb3.callbacks import PolicySyncCallback, RewardLoggerCallback
    from semi_reward.sb3.extractor import multimodal_policy_kwargs
    from semi_reward.sb3.rollout import ScoreRolloutCallback

    torch.set_num_threads(config.threads)
    reuse_freed_memory()
    echo = make_echo(config)
    out = config.out_dir()
    settings = dataclasses.asdict(config)
    resumed = load_checkpoint(out, settings) if config.resume else None

    venv = make_vec_env(config.env, config.n_envs, seed=config.seed, env_kwargs=config.env_kwargs, vec=config.vec)
    recorder = ActionRecorder(venv)
    try:
        wrapped, reward, modalities = build_reward_env(config, recorder)
        if resumed is not None:
            how = restore_envs(wrapped, recorder, resumed)
            echo(f"semi-explore: resumed {out}/ at {resumed['num_timesteps']} steps (envs restored "
                 + ("from their saved states)" if how == "states" else f"by replaying {len(resumed['actions'])} "
                    "recorded env steps)"))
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
                                                  modality_dropout=config.modality_dropout, autocast=autocast_enabled(config)),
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
    stop = StopOnSignal(echo)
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
    if config.video:
        files["video"] = _reward_video(config, model, reward, out)
    echo(f"wrote {', '.join(str(p) for p in files.values())}")
    return ExploreResult(rows=rows, metric=exploration.metric, out_dir=out, files=files, model=model, reward=reward)



def _reward_video(config: ExploreConfig, model: Any, reward: Any, out: Path) -> Path:
    """One episode of the trained agent (a seed no training env had) above its reward's components."""
    import gymnasium as gym

    from semi_gym.reward_video import play_and_score, write_reward_video

    env = checked_make(config.env, config.env_kwargs, lambda: gym.make(config.env, **config.env_kwargs))
    try:
        episode = play_and_score(env, reward, lambda obs: model.predict(obs, deterministic=False)[0], steps=500,
                                 seed=config.seed + 10_000)
    finally:
        env.close()
    return write_reward_video(out / "reward_video", episode,
                              title=f"{config.env}  reward {config.reward}  agent after {model.num_timesteps} steps")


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


def build_reward_env(config: ExploreConfig, venv: Any) -> tuple[Any, Any, dict[str, str]]:
    """The reward and the wrapped venv; a bad env or ``--reward-kwargs`` is a ``ValueError`` naming the fix."""
    from gymnasium import spaces

    from semi_reward.modalities import resolve_modalities

    if not isinstance(venv.observation_space, spaces.Dict):
        raise ValueError(
            f"{config.env} has a {type(venv.observation_space).__name__} observation space; semi-explore needs "
            "a Dict of modalities (e.g. image and audio). Fix: pass --env with a SEMI/ id (e.g. "
            "SEMI/Paddle-AV-v0 or SEMI/FetchPush-RGBD-v0), or wrap a pixel env into a Dict env of your own."
        )
    metadata = env_metadata(venv)
    modalities = resolve_modalities(venv.observation_space, modalities=config.modalities, metadata=metadata)
    if config.reward == "none":
        from semi_gym.vec_wrappers import ScaledReward

        return ScaledReward(venv, config.extrinsic_coef), None, modalities
    reward_kwargs = {"modalities": modalities, "feature_dim": config.feature_dim, "seed": config.seed,
                     "device": config.device, "autocast": autocast_enabled(config), **config.reward_kwargs}
    try:
        reward = build_reward(config.reward, venv.observation_space, venv.action_space, **reward_kwargs)
    except TypeError as exc:
        raise ValueError(f"--reward-kwargs {json.dumps(config.reward_kwargs)}: {exc}") from exc
    wrapped = wrap_reward(venv, reward, intrinsic_coef=config.intrinsic_coef,
                          extrinsic_coef=config.extrinsic_coef, gamma=config.gamma, score_per=config.score_per)
    return wrapped, reward, modalities


