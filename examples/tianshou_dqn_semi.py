"""DQN with a SEMI intrinsic reward in tianshou: ``IntrinsicRewardWrapper`` envs, ``Collector`` and ``DQN.update``.

The reward wrapper is an ordinary ``gymnasium.Wrapper``, so tianshou's ``DummyVectorEnv`` steps
envs whose reward is already the normalized intrinsic reward, and the reward trains inside
``env.step``. tianshou keeps ``Dict`` observations as a ``Batch`` of their keys; the Q-network
below reads each key of the env's modalities: a small CNN on images, a linear layer on audio or
state vectors, the features summed into one head. Every info value of a ``SEMI/`` env keeps its
shape from step to step (the events of a step are one ``frozenset``), which tianshou's
fixed-shape buffers need. The loop is written out (collect, then one update per collected batch
of steps) so that it reads top to bottom; ``algorithm.run_training(OffPolicyTrainerParams(...))``
does the same with logging.

Needs ``pip install -e .[tianshou]``. Usage::

    python examples/tianshou_dqn_semi.py --steps 2000
    python examples/tianshou_dqn_semi.py --env-id SEMI/Paddle-AV-v0 --reward rnd
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping, Sequence

import gymnasium as gym
import numpy as np
import torch
from tianshou.algorithm import DQN
from tianshou.algorithm.modelfree.dqn import DiscreteQLearningPolicy
from tianshou.algorithm.optim import AdamOptimizerFactory
from tianshou.data import Collector, VectorReplayBuffer
from tianshou.env import DummyVectorEnv
from tianshou.utils.torch_utils import policy_within_training_step, torch_train_mode
from torch import nn

import semi_envs  # noqa: F401  (registers the SEMI/ ids)
from semi_reward import IntrinsicRewardWrapper, make_reward


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env-id", default="SEMI/MazeChase-AV-v0", help="a SEMI/ id with Discrete actions")
    p.add_argument("--reward", default="semi-pa", help="a semi_reward.make_reward spec")
    p.add_argument("--steps", type=int, default=2000, help="env steps over all envs")
    p.add_argument("--num-envs", type=int, default=2)
    p.add_argument("--step-per-collect", type=int, default=100, help="env steps between updates")
    p.add_argument("--batch-size", type=int, default=64)
    p.add_argument("--buffer-size", type=int, default=10_000)
    p.add_argument("--eps", type=float, default=0.1, help="epsilon-greedy exploration while training")
    p.add_argument("--reward-batch", type=int, default=64, help="the reward's minibatch size")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--env-kwargs", type=json.loads, default={})
    return p.parse_args(argv)


class QNet(nn.Module):
    """Q-values from a ``Dict`` observation: a CNN per image key, a linear layer per vector key."""

    def __init__(self, space: gym.spaces.Dict, modalities: Mapping[str, str], n_actions: int, width: int = 64):
        super().__init__()
        self.keys = list(modalities)
        self.kinds = dict(modalities)
        self.encoders = nn.ModuleDict()
        for key in self.keys:
            shape = space[key].shape
            if self.kinds[key] in ("image", "depth"):
                self.encoders[key] = nn.Sequential(
                    nn.Conv2d(shape[-1], 16, 8, stride=4), nn.ReLU(), nn.Conv2d(16, 32, 4, stride=2), nn.ReLU(),
                    nn.AdaptiveAvgPool2d(4), nn.Flatten(), nn.Linear(32 * 16, width), nn.ReLU())
            else:
                self.encoders[key] = nn.Sequential(nn.Flatten(), nn.Linear(int(np.prod(shape)), width), nn.ReLU())
        self.head = nn.Linear(width, n_actions)

    def forward(self, obs, state=None, info=None):
        total = 0
        for key in self.keys:
            x = torch.as_tensor(np.asarray(obs[key]), dtype=torch.float32)
            if self.kinds[key] in ("image", "depth"):
                x = x.permute(0, 3, 1, 2) / (255.0 if self.kinds[key] == "image" else 1.0)
            total = total + self.encoders[key](x)
        return self.head(total), state


def make_env(env_id: str, reward_spec: str, env_kwargs: Mapping, seed: int, reward_batch: int,
             rewards: list) -> gym.Env:
    """The env wrapped with its own reward model (kept in ``rewards`` too, to read its counters)."""
    env = gym.make(env_id, **dict(env_kwargs))
    reward = make_reward(reward_spec, env.observation_space, env.action_space, metadata=env.unwrapped.metadata,
                         seed=seed, batch_size=reward_batch)
    rewards.append(reward)
    return IntrinsicRewardWrapper(env, reward)


def main(argv: Sequence[str] | None = None) -> dict:
    args = parse_args(argv)
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    reward_models: list = []
    envs = DummyVectorEnv([lambda i=i: make_env(args.env_id, args.reward, args.env_kwargs, args.seed + i,
                                                args.reward_batch, reward_models) for i in range(args.num_envs)])
    envs.seed(args.seed)
    probe = gym.make(args.env_id, **args.env_kwargs)
    modalities = probe.unwrapped.metadata["modalities"]
    net = QNet(probe.observation_space, modalities, int(probe.action_space.n))
    policy = DiscreteQLearningPolicy(model=net, action_space=probe.action_space, eps_training=args.eps)
    probe.close()
    algorithm = DQN(policy=policy, optim=AdamOptimizerFactory(lr=1e-3), gamma=0.99, target_update_freq=100)
    buffer = VectorReplayBuffer(args.buffer_size, args.num_envs)
    collector = Collector(algorithm, envs, buffer, exploration_noise=True)
    collector.reset()
    before = [p.detach().clone() for p in net.parameters()]
    steps = updates = 0
    rewards: list[float] = []
    while steps < args.steps:
        with policy_within_training_step(policy), torch_train_mode(policy, False):  # acting: epsilon-greedy
            stats = collector.collect(n_step=args.step_per_collect)
        steps += int(stats.n_collected_steps)
        rewards.append(float(np.mean(buffer.rew[buffer.sample_indices(0)])))  # every stored step
        if len(buffer) >= args.batch_size:
            with policy_within_training_step(policy), torch_train_mode(policy):
                algorithm.update(buffer, args.batch_size)
            updates += 1
    out = {
        "steps": steps,
        "dqn_updates": updates,
        "reward_updates": int(sum(r.num_updates for r in reward_models)),
        "policy_changed": any(not torch.equal(a, b) for a, b in zip(before, net.parameters(), strict=True)),
        "mean_intrinsic_reward": float(np.mean(rewards)) if rewards else float("nan"),
        "events_stored": sorted({e for ev in buffer.info.events[buffer.sample_indices(0)] for e in ev}),
    }
    envs.close()
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
