"""``semi-explore --backend rllib``: PPO on Ray RLlib env runners, the intrinsic reward on the Learner.

The same job as the SB3 backend (:mod:`semi_gym.explore`), scaled out with RLlib's new API stack:

* ``--num-env-runners N`` env-runner processes (Ray actors; 0 steps the envs in the driver),
  each stepping ``--num-envs-per-runner K`` copies of the env (default ``--n-envs / max(1, N)``);
  one PPO iteration is ``max(1, N) * K * --n-steps`` transitions;
* the policy is :class:`semi_reward.rllib.MultiModalPPOModule` (the reward model's encoders, one
  per modality, fused with modality dropout, Eq. 3);
* the reward (any ``--reward`` spec) is :class:`semi_reward.rllib.IntrinsicRewardModule`, a
  learner-only module whose connector scores, trains on and normalises every train batch before
  GAE; SEMI's pi_r is a copy of the policy's weights, refreshed every ``--sync-every`` steps.

PPO's settings follow the SB3 backend's (SB3's defaults where RLlib's differ): GAE lambda 0.95,
clip 0.2, value-loss weight 0.5, no value clipping, global gradient-norm clip 0.5, no KL term.

Files written to ``--out``, as the SB3 backend's: ``progress.csv`` (same columns; the ``train/``
columns are RLlib's loss names), ``curve.png``, ``config.json``, ``reward.pt`` (the reward model,
``semi_reward.IntrinsicReward.load``), and ``checkpoint/`` (its ``algorithm/`` for ``Algorithm.from_checkpoint``,
holding the reward model, its normalizers and pi_r too; written every ``--checkpoint-every``
iterations and at the end; ``--resume`` continues from it: :func:`save_checkpoint`).

Envs: every id that ``gym.make`` builds after ``import semi_envs`` (all ``SEMI/`` ids, ALE ids with
ale-py), registered for RLlib with :func:`ray.tune.registry.register_env` under :data:`ENV_NAME`
(:func:`make_env` imports ``semi_envs`` in each env-runner process). Seeds: env ``i`` of runner
``w`` is reset first with a seed drawn from ``SeedSequence([seed, w, i])``, distinct for every
runner and env (RLlib's own ``seed + w + i`` would repeat across runners).
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from semi_gym.allocator import reuse_freed_memory
from semi_gym.envs import check_env_kwargs, checked_make, register_ids
from semi_gym.outputs import plot_curve, write_csv, write_text
from semi_gym.ray_cluster import cluster_resources, init_local_ray, join_ray, ray_address
from semi_gym.run_config import ExploreConfig, ExploreResult, Interrupted, StopOnSignal, make_echo

__all__ = ["ENV_NAME", "make_env", "PerEnvSeed", "episode_stats_callback_class", "build_algorithm_config",
           "local_reward_module", "probe_env", "run", "runner_layout"]

#: the name under which :func:`make_env` is registered with ``ray.tune.registry.register_env``
ENV_NAME = "semi_gym_env"


class PerEnvSeed(gym.Wrapper):
    """Turns the seed RLlib gives env ``i`` of runner ``w`` (``seed + w + i``) into one unique to ``(w, i)``.

    Example:
        >>> env = PerEnvSeed(gym.make("CartPole-v1"), seed=0, worker_index=1)
        >>> env.derived_seed(2) == env.derived_seed(2), env.derived_seed(2) == PerEnvSeed(
        ...     gym.make("CartPole-v1"), seed=0, worker_index=2).derived_seed(1)
        (True, False)
    """

    def __init__(self, env: gym.Env, seed: int, worker_index: int) -> None:
        super().__init__(env)
        self.base_seed, self.worker_index = int(seed), int(worker_index)

    def derived_seed(self, seed: int) -> int:
        index = int(seed) - self.base_seed - self.worker_index  # this env's place in its runner
        return int(np.random.SeedSequence([self.base_seed, self.worker_index, index % 2**32]).generate_state(1)[0])

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        if seed is not None:
            seed = self.derived_seed(seed)
            self.env.action_space.seed(seed)
        return self.env.reset(seed=seed, options=options)


def make_env(env_config: Mapping[str, Any]) -> gym.Env:
    """RLlib env creator: ``env_config`` holds ``env_id``, ``env_kwargs`` and ``seed`` (an ``EnvContext``)."""
    import torch

    torch.set_num_threads(int(env_config.get("threads", 1)))  # env runners share the machine's cores
    reuse_freed_memory()
    env_id = str(env_config["env_id"])
    register_ids(env_id)
    env = gym.make(env_id, **dict(env_config.get("env_kwargs") or {}))
    return PerEnvSeed(env, int(env_config.get("seed", 0)), int(getattr(env_config, "worker_index", 0)))


def episode_stats_callback_class() -> type:
    """The ``RLlibCallback`` class that records finished episodes on the env runners (built here: it needs ray)."""
    from ray.rllib.callbacks.callbacks import RLlibCallback

    class EpisodeStatsCallback(RLlibCallback):
        """Per finished episode on the env runner: env return, whether the robot touched the object, score.

        Kept on the env runner (``env_runner.semi_episode_stats``) until the driver collects them
        after each iteration: the exploration metric is per iteration, RLlib's own return metric is
        a moving window.
        """

        def on_episode_step(self, *, episode: Any, **kwargs: Any) -> None:
            info = episode.get_infos(-1)
            if isinstance(info, Mapping) and "interaction" in info:
                episode.custom_data["touched"] = bool(episode.custom_data.get("touched", False)
                                                      or np.any(info["interaction"]))

        def on_episode_end(self, *, episode: Any, prev_episode_chunks: Any = None, env_runner: Any = None,
                           **kwargs: Any) -> None:
            ret = float(episode.get_return()) + sum(float(c.get_return()) for c in (prev_episode_chunks or ()))
            info = episode.get_infos(-1)
            stats = {"return": ret, "touched": episode.custom_data.get("touched")}
            if isinstance(info, Mapping) and "score" in info:
                stats["score"] = float(info["score"])
            if env_runner is not None:
                if not hasattr(env_runner, "semi_episode_stats"):
                    env_runner.semi_episode_stats = []
                env_runner.semi_episode_stats.append(stats)

    return EpisodeStatsCallback


def _pop_stats(env_runner: Any) -> list[dict[str, Any]]:
    stats = list(getattr(env_runner, "semi_episode_stats", []))
    env_runner.semi_episode_stats = []
    return stats


def probe_env(config: ExploreConfig) -> tuple[gym.spaces.Dict, gym.spaces.Space, dict[str, Any]]:
    """Build one env in the driver: a bad id or option fails here with the SB3 backend's message."""
    register_ids(config.env)
    if ":" not in config.env and config.env not in gym.registry:
        import difflib

        known = sorted(i for i in gym.registry if i.startswith("SEMI/"))
        close = difflib.get_close_matches(config.env, list(gym.registry), n=3, cutoff=0.5)
        hint = f" Did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
        raise ValueError(f"Unknown env id {config.env!r}.{hint} Registered SEMI ids: {known}. Fix: pass --env with one of them.")
    check_env_kwargs(config.env, config.env_kwargs)
    env = checked_make(config.env, config.env_kwargs, lambda: gym.make(config.env, **dict(config.env_kwargs)))
    try:
        obs_space, act_space, meta = env.observation_space, env.action_space, dict(env.metadata or {})
    finally:
        env.close()
    if not isinstance(obs_space, gym.spaces.Dict):
        raise ValueError(
            f"{config.env} has a {type(obs_space).__name__} observation space; semi-explore needs a Dict of "
            "modalities (e.g. image and audio). Fix: pass --env with a SEMI/ id (e.g. SEMI/Paddle-AV-v0)."
        )
    return obs_space, act_space, meta


def runner_layout(config: ExploreConfig) -> tuple[int, int, int]:
    """``(env runners, envs per runner, transitions per iteration)`` of a config."""
    runners = int(config.num_env_runners)
    per_runner = int(config.num_envs_per_runner or max(1, config.n_envs // max(1, runners)))
    return runners, per_runner, max(1, runners) * per_runner * int(config.n_steps)


def build_algorithm_config(config: ExploreConfig, observation_space: gym.spaces.Dict, action_space: gym.spaces.Space,
                           metadata: Mapping[str, Any]) -> Any:
    """The RLlib ``PPOConfig`` of a run (env registered separately under :data:`ENV_NAME`)."""
    from ray.rllib.algorithms.ppo import PPOConfig

    from semi_reward.modalities import resolve_modalities
    from semi_reward.rllib import IntrinsicRewardPPOLearner, multisensory_module_spec

    runners, per_runner, rollout = runner_layout(config)
    modalities = resolve_modalities(observation_space, modalities=config.modalities, metadata=metadata)
    cuda = config.device.startswith("cuda") or (config.device == "auto" and _cuda())
    reward_kwargs = {"seed": config.seed, "device": "cuda" if cuda else "cpu", **config.reward_kwargs}
    spec = multisensory_module_spec(
        observation_space, action_space, reward=config.reward, reward_kwargs=reward_kwargs, modalities=modalities,
        feature_dim=config.feature_dim, modality_dropout=config.modality_dropout,
        intrinsic_coef=config.intrinsic_coef, extrinsic_coef=config.extrinsic_coef, gamma=config.gamma,
        sync_every=config.sync_every, policy_sync=config.policy_sync)
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config={"env_id": config.env, "env_kwargs": dict(config.env_kwargs),
                                           "seed": config.seed, "threads": 1})
        .env_runners(num_env_runners=runners, num_envs_per_env_runner=per_runner,
                     rollout_fragment_length=config.n_steps, num_cpus_per_env_runner=1)
        .learners(num_learners=0, num_gpus_per_learner=1 if cuda else 0, learner_class=IntrinsicRewardPPOLearner)
        .training(train_batch_size_per_learner=rollout, minibatch_size=min(config.batch_size, rollout),
                  num_epochs=config.n_epochs, lr=config.learning_rate, gamma=config.gamma, lambda_=0.95,
                  entropy_coeff=config.ent_coef, clip_param=0.2, vf_loss_coeff=0.5, vf_clip_param=float("inf"),
                  use_kl_loss=False, grad_clip=0.5, grad_clip_by="global_norm")
        .rl_module(rl_module_spec=spec)
        .callbacks(episode_stats_callback_class())
        .debugging(seed=config.seed, log_level="ERROR")
    )


def _cuda() -> bool:
    import torch

    return torch.cuda.is_available()


def _reward_values(algo: Any) -> tuple[dict[str, float], int]:
    from semi_reward.rllib import REWARD_MODULE_ID

    def read(learner: Any) -> tuple[dict[str, float], int]:
        module = learner.module[REWARD_MODULE_ID].unwrapped()
        return dict(module.last_values), int(module.num_transitions)

    return next(iter(algo.learner_group.foreach_learner(read))).get()


def local_reward_module(algo: Any) -> Any:
    """The :class:`~semi_reward.rllib.IntrinsicRewardModule` of an algorithm whose Learner is local."""
    from semi_reward.rllib import REWARD_MODULE_ID

    learner = getattr(algo.learner_group, "_learner", None)
    if learner is None:
        raise ValueError("the Learner is a remote actor; read the reward with algo.learner_group.foreach_learner(...)")
    return learner.module[REWARD_MODULE_ID].unwrapped()


def _row(iteration: int, timesteps: int, t0: float, episodes: list[dict[str, Any]], metric: str,
         values: Mapping[str, float], learner_results: Mapping[str, Any]) -> dict[str, float]:
    touched = [float(e["touched"]) for e in episodes if e.get("touched") is not None]
    row: dict[str, float] = {
        "iteration": int(iteration),
        "timesteps": int(timesteps),
        "time_s": round(time.perf_counter() - t0, 3),
        "episodes": int(len(episodes)),
        "interaction_rate": float(np.mean(touched)) if (touched and metric == "interaction_rate") else math.nan,
        "extrinsic_return": float(np.mean([e["return"] for e in episodes])) if episodes else math.nan,
    }
    scores = [e["score"] for e in episodes if "score" in e]
    if scores:
        row["score"] = float(np.mean(scores))
    row.update(values)
    for key in ("policy_loss", "vf_loss", "entropy", "mean_kl_loss", "vf_explained_var"):
        if key in learner_results:
            row[f"train/{key}"] = float(np.asarray(learner_results[key]))
    return row


def _node_address(env_runner: Any) -> str:
    import ray

    return ray.util.get_node_ip_address()


def save_checkpoint(algo: Any, out: Path, config: Mapping[str, Any], rows: list[dict[str, float]], metric: str) -> Path:
    """Write ``<out>/checkpoint/`` (atomically replacing the previous one): RLlib's own checkpoint of
    the algorithm in ``algorithm/`` (``Algorithm.from_checkpoint``; the learner's modules and
    optimizer, the reward model with its buffer, normalizers and pi_r, the env runners' connector
    states) and ``state.pt`` (the options, the progress rows so far and the report's metric)."""
    import torch

    from semi_gym.checkpoint import CHECKPOINT_FORMAT, checkpoint_dir, swap_in

    final = checkpoint_dir(out)
    tmp = final.with_name("checkpoint.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    algo.save_to_path(str((tmp / "algorithm").resolve()))
    torch.save({"format": CHECKPOINT_FORMAT, "config": dict(config), "rows": list(rows), "metric": metric},
               tmp / "state.pt")
    swap_in(tmp, final)
    return final


def run(config: ExploreConfig) -> ExploreResult:
    """Train RLlib PPO with ``config.reward`` on ``config.env``; write the SB3 backend's files."""
    try:
        import ray
        from ray.tune.registry import register_env
    except ImportError as exc:
        raise ImportError(
            "--backend rllib needs Ray RLlib: pip install 'semi-gym[rllib]' in an environment of its own "
            "(it pins gymnasium 1.2.2): SEMI_RLLIB=1 bash scripts/install.sh, then .venv-rllib/bin/semi-explore."
        ) from exc
    import torch
    from ray.rllib.core import DEFAULT_MODULE_ID
    from ray.rllib.utils.metrics import ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME

    from semi_gym.checkpoint import load_checkpoint

    config.validate()
    if config.vec != "dummy":
        raise ValueError("--vec is an SB3 option; with --backend rllib the env runners are the processes. "
                         "Fix: drop --vec and set --num-env-runners N.")
    torch.set_num_threads(config.threads)
    reuse_freed_memory()
    echo = make_echo(config)
    obs_space, act_space, meta = probe_env(config)
    runners, per_runner, rollout = runner_layout(config)
    algo_config = build_algorithm_config(config, obs_space, act_space, meta)

    address = ray_address(config.ray_address)
    started = not ray.is_initialized()
    if started and address:
        join_ray(address)
    elif started:
        init_local_ray(runners)
    cluster = cluster_resources()
    register_env(ENV_NAME, make_env)
    out = config.out_dir()
    out.mkdir(parents=True, exist_ok=True)
    iterations = math.ceil(config.steps / rollout)
    echo(f"semi-explore: RLlib PPO on {config.env} with reward {config.reward!r} for {iterations} iterations of "
         f"{rollout} steps ({runners} env runners x {per_runner} envs x {config.n_steps} steps) on Ray "
         f"{'at ' + address if address else 'started here'}: {len(cluster['nodes'])} node(s), "
         f"{cluster['cpus']:g} CPUs, {cluster['gpus']:g} GPUs; output {out}/")
    settings = dataclasses.asdict(config)
    resumed = load_checkpoint(out, settings) if config.resume else None
    rows: list[dict[str, float]] = []
    metric = "extrinsic_return"
    algo = algo_config.build_algo()
    bar = None
    stop = StopOnSignal(echo)
    try:
        if resumed is not None:
            algo.restore_from_path(str((resumed["folder"] / "algorithm").resolve()))
            rows, metric = list(resumed["rows"]), resumed["metric"]
            echo(f"semi-explore: resumed {out}/ at iteration {len(rows)} (the learner, the reward model and their "
                 "optimizers from the checkpoint; the env runners start new episodes)")
        runner_nodes = sorted(set(algo.env_runner_group.foreach_env_runner(_node_address,
                                                                            local_env_runner=runners == 0)))
        echo(f"semi-explore: env runners on {', '.join(runner_nodes)}")
        write_text(out / "config.json", json.dumps({**settings, "ray_cluster": cluster,
                                                    "env_runner_nodes": runner_nodes}, indent=2) + "\n")
        if config.progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=iterations * rollout, initial=len(rows) * rollout, unit="step", desc="semi-explore",
                       dynamic_ncols=True, mininterval=1.0)
        t0 = time.perf_counter() - (rows[-1]["time_s"] if rows else 0.0)
        stop.__enter__()
        for it in range(len(rows) + 1, iterations + 1):
            result = algo.train()
            episodes = [s for batch in algo.env_runner_group.foreach_env_runner(_pop_stats) for s in batch]
            if any(e.get("touched") is not None for e in episodes):
                metric = "interaction_rate"
            values, _ = _reward_values(algo)
            # env steps sampled, as RLlib counts them: its runners sample a few steps more than an
            # iteration's size when episodes end inside it (771 after 3 iterations of 256), and those
            # steps happened, so the column is not rounded to multiples of the iteration
            timesteps = int(result[ENV_RUNNER_RESULTS][NUM_ENV_STEPS_SAMPLED_LIFETIME])
            learner_results = result.get("learners", {}).get(DEFAULT_MODULE_ID, {})
            row = _row(it, timesteps, t0, episodes, metric, values, learner_results)
            rows.append(row)
            write_csv(out / "progress.csv", rows)
            if bar is not None:
                bar.update(rollout)
            parts = [f"iter {it:3d}", f"steps {timesteps:7d}", f"eps {len(episodes):3d}", f"{metric} {row[metric]:.3f}"]
            parts += [f"{k.split('/', 1)[1]} {v:.3g}" for k, v in row.items() if k.startswith("reward/")]
            echo("  ".join(parts))
            if stop.signum is not None or (config.checkpoint_every and it % config.checkpoint_every == 0):
                save_checkpoint(algo, out, settings, rows, metric)
            if stop.signum is not None:
                import signal

                raise Interrupted(int(stop.signum), f"{signal.Signals(stop.signum).name} at iteration {it}: checkpoint "
                                  f"written to {out}/checkpoint. Resume: the same command with --resume.")
        stop.__exit__()
        files = {"csv": out / "progress.csv", "png": out / "curve.png", "checkpoint": out / "checkpoint",
                 "reward": out / "reward.pt", "config": out / "config.json"}
        save_checkpoint(algo, out, settings, rows, metric)
        plot_curve(rows, metric, files["png"], title=f"{config.env} - {config.reward} (RLlib)")
        reward = local_reward_module(algo).reward
        reward.save(files["reward"])
    finally:
        stop.__exit__()
        if bar is not None:
            bar.close()
        algo.stop()
        if started:
            ray.shutdown()
    echo(f"wrote {', '.join(str(p) for p in files.values())}")
    return ExploreResult(rows=rows, metric=metric, out_dir=out, files=files, model=None, reward=reward)
