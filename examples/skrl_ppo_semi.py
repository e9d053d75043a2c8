"""PPO with SEMI intrinsic rewards in skrl: ``wrap_env(IntrinsicRewardWrapper(env))`` + ``SequentialTrainer``.

The reward wrapper is an ordinary ``gymnasium.Wrapper``, so skrl sees an env whose reward is
already the (normalized) intrinsic reward, and SEMI trains inside ``env.step``. skrl's trainer
steps the env under ``torch.no_grad()``; the reward switches gradients back on for its own
training rounds. skrl flattens ``Dict`` observations into one float tensor; the models below
unflatten it (``unflatten_tensorized_space``) back into its keys: a small CNN on every image key
(RGB, depth), a linear layer on every other key (audio, state). The policy is categorical for
``Discrete`` actions (the games) and Gaussian, clipped to the bounds, for ``Box`` actions (Fetch).
``headless=True`` keeps the trainer from calling ``env.render()`` every step.

Needs ``pip install -e .[skrl]``. Usage::

    python examples/skrl_ppo_semi.py --timesteps 4096
    python examples/skrl_ppo_semi.py --env-id SEMI/LaneShooter-AV-v0 --reward rnd
    MUJOCO_GL=egl python examples/skrl_ppo_semi.py --env-id SEMI/FetchPush-RGBD-v0 --reward semi-pa
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping, Sequence

import gymnasium as gym
import numpy as np
import torch
from skrl.agents.torch.ppo import PPO, PPO_CFG
from skrl.envs.wrappers.torch import wrap_env
from skrl.memories.torch import RandomMemory
from skrl.models.torch import CategoricalMixin, DeterministicMixin, GaussianMixin, Model
from skrl.trainers.torch import SequentialTrainer
from skrl.utils.spaces.torch import unflatten_tensorized_space
from torch import nn

import semi_envs  # noqa: F401  (registers the SEMI/ ids)
from semi_reward import IntrinsicRewardWrapper, make_reward


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env-id", default="SEMI/Paddle-AV-v0", help="a SEMI/ id (an AV game or a Fetch RGB-D env)")
    p.add_argument("--env-kwargs", type=json.loads, default={}, help="JSON object passed to gym.make")
    p.add_argument("--reward", default="semi", help="intrinsic reward spec for semi_reward.make_reward")
    p.add_argument("--timesteps", type=int, default=20_000, help="env steps in all")
    p.add_argument("--rollouts", type=int, default=128, help="env steps per PPO update")
    p.add_argument("--epochs", type=int, default=2, help="PPO epochs per update")
    p.add_argument("--mini-batches", type=int, default=2, help="PPO minibatches per epoch")
    p.add_argument("--lr", type=float, default=3e-4, help="agent learning rate")
    p.add_argument("--reward-batch", type=int, default=64, help="the intrinsic reward's batch_size and train_freq")
    p.add_argument("--seed", type=int, default=0, help="seed of the env, the reward and the agent")
    p.add_argument("--threads", type=int, default=1, help="torch threads (1 avoids oversubscription on small machines)")
    return p.parse_args(argv)


class Features(nn.Module):
    """The flat skrl observation -> one feature vector: a CNN per image key ``(H, W, C)``, a
    linear layer per other key, their outputs summed. Inputs are scaled by the space's bounds."""

    def __init__(self, space: gym.spaces.Dict, dim: int = 64):
        super().__init__()
        self.space = space
        self.nets = nn.ModuleDict()
        self.scale: dict[str, float] = {}
        for k, sub in space.spaces.items():
            self.scale[k] = max(abs(float(sub.high.max())), 1e-6) if np.isfinite(sub.high).all() else 1.0
            if len(sub.shape) == 3:
                h, w, c = sub.shape
                cnn = nn.Sequential(nn.Conv2d(c, 16, 8, 4), nn.ReLU(), nn.Conv2d(16, 32, 4, 2), nn.ReLU(), nn.Flatten())
                with torch.no_grad():
                    n = cnn(torch.zeros(1, c, h, w)).shape[1]
                self.nets[k] = nn.Sequential(cnn, nn.Linear(n, dim), nn.ReLU())
            else:
                self.nets[k] = nn.Sequential(nn.Linear(int(np.prod(sub.shape)), dim), nn.ReLU())

    def forward(self, flat: torch.Tensor) -> torch.Tensor:
        obs = unflatten_tensorized_space(self.space, flat)
        out = None
        for k, net in self.nets.items():
            x = obs[k].float() / self.scale[k]
            f = net(x.permute(0, 3, 1, 2) if x.ndim == 4 else x.reshape(x.shape[0], -1))
            out = f if out is None else out + f
        return out


class CategoricalPolicy(CategoricalMixin, Model):
    def __init__(self, observation_space, action_space, device, features: Features):
        Model.__init__(self, observation_space=observation_space, action_space=action_space, device=device)
        CategoricalMixin.__init__(self, unnormalized_log_prob=True)
        self.features, self.head = features, nn.Linear(64, action_space.n)

    def compute(self, inputs, role=""):
        return self.head(self.features(inputs["observations"])), {}


class GaussianPolicy(GaussianMixin, Model):
    def __init__(self, observation_space, action_space, device, features: Features):
        Model.__init__(self, observation_space=observation_space, action_space=action_space, device=device)
        GaussianMixin.__init__(self, clip_actions=True)
        n = int(np.prod(action_space.shape))
        self.features, self.head = features, nn.Linear(64, n)
        self.log_std = nn.Parameter(torch.full((n,), -0.5))

    def compute(self, inputs, role=""):
        return torch.tanh(self.head(self.features(inputs["observations"]))), {"log_std": self.log_std}


class Value(DeterministicMixin, Model):
    def __init__(self, observation_space, action_space, device, features: Features):
        Model.__init__(self, observation_space=observation_space, action_space=action_space, device=device)
        DeterministicMixin.__init__(self)
        self.features, self.head = features, nn.Linear(64, 1)

    def compute(self, inputs, role=""):
        return self.head(self.features(inputs["observations"])), {}


def make_env(env_id: str, reward_spec: str, reward_batch: int, seed: int,
             env_kwargs: Mapping | None = None) -> IntrinsicRewardWrapper:
    """The SEMI env with its intrinsic reward (a Gymnasium env, for skrl's ``wrap_env``)."""
    env = gym.make(env_id, **dict(env_kwargs or {}))
    reward = make_reward(reward_spec, env.observation_space, env.action_space, metadata=env.metadata,
                         batch_size=reward_batch, learning_starts=reward_batch, train_freq=reward_batch, seed=seed)
    return IntrinsicRewardWrapper(env, reward)


def main(argv: Sequence[str] | None = None) -> dict[str, float]:
    """Train; returns a summary (timesteps, the reward's training rounds, whether the policy learned)."""
    args = parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    wrapped = make_env(args.env_id, args.reward, args.reward_batch, args.seed, args.env_kwargs)
    env = wrap_env(wrapped, wrapper="gymnasium", verbose=False)
    device = env.device
    policy_cls = CategoricalPolicy if isinstance(wrapped.action_space, gym.spaces.Discrete) else GaussianPolicy
    models = {"policy": policy_cls(env.observation_space, env.action_space, device, Features(wrapped.observation_space)),
              "value": Value(env.observation_space, env.action_space, device, Features(wrapped.observation_space))}
    before = [p.detach().clone() for p in models["policy"].parameters()]
    memory = RandomMemory(memory_size=args.rollouts, num_envs=env.num_envs, device=device)
    cfg = PPO_CFG(rollouts=args.rollouts, learning_epochs=args.epochs, mini_batches=args.mini_batches,
                  learning_rate=args.lr, entropy_loss_scale=0.01)
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    agent = PPO(models=models, memory=memory, observation_space=env.observation_space,
                action_space=env.action_space, device=device, cfg=cfg)
    trainer = SequentialTrainer(env=env, agents=agent,
                                cfg={"timesteps": args.timesteps, "headless": True, "disable_progressbar": True,
                                     "close_environment_at_exit": False})
    trainer.train()
    print(f"{args.timesteps} steps: reward updates {wrapped.reward.num_updates}")
    changed = any(not torch.equal(a, b.detach()) for a, b in zip(before, models["policy"].parameters(), strict=True))
    summary = {"timesteps": args.timesteps, "reward_updates": wrapped.reward.num_updates, "policy_changed": changed}
    env.close()
    return summary


if __name__ == "__main__":
    main()
