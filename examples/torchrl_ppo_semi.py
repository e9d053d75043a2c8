"""PPO with SEMI intrinsic rewards in TorchRL: ``GymWrapper(IntrinsicRewardWrapper(env))`` + ``Collector``.

The reward wrapper is an ordinary ``gymnasium.Wrapper``: TorchRL sees an env whose reward is
already the (normalized) intrinsic reward, and SEMI trains inside ``env.step``. TorchRL's
collector steps the env under ``torch.no_grad()``; the reward switches gradients back on for its
own training rounds, so nothing special is needed here.

The agent: a small CNN on every image key (RGB, depth) and a linear layer on every other key
(audio, state), features summed; a categorical actor for ``Discrete`` actions (the games), a
tanh-Gaussian one for ``Box`` actions (Fetch), and a value head; ``ClipPPOLoss`` with ``GAE``, a
few epochs per collected batch.

Needs ``pip install -e .[torchrl]``. Usage::

    python examples/torchrl_ppo_semi.py --total-frames 4096
    python examples/torchrl_ppo_semi.py --env-id SEMI/LaneShooter-AV-v0 --reward rnd
    MUJOCO_GL=egl python examples/torchrl_ppo_semi.py --env-id SEMI/FetchPush-RGBD-v0 --reward semi-pa
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping, Sequence

import gymnasium as gym
import numpy as np
import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import GymWrapper
from torchrl.modules import ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

import semi_envs  # noqa: F401  (registers the SEMI/ ids)
from semi_reward import IntrinsicRewardWrapper, make_reward


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env-id", default="SEMI/Paddle-AV-v0", help="a SEMI/ id (an AV game or a Fetch RGB-D env)")
    p.add_argument("--env-kwargs", type=json.loads, default={}, help="JSON object passed to gym.make")
    p.add_argument("--reward", default="semi", help="intrinsic reward spec for semi_reward.make_reward")
    p.add_argument("--total-frames", type=int, default=20_000, help="env steps in all")
    p.add_argument("--frames-per-batch", type=int, default=256, help="env steps per PPO update")
    p.add_argument("--epochs", type=int, default=2, help="PPO epochs per batch")
    p.add_argument("--minibatch", type=int, default=64, help="PPO minibatch size")
    p.add_argument("--lr", type=float, default=3e-4, help="agent learning rate")
    p.add_argument("--reward-batch", type=int, default=64, help="the intrinsic reward's batch_size and train_freq")
    p.add_argument("--seed", type=int, default=0, help="seed of the env, the reward and the agent")
    p.add_argument("--threads", type=int, default=1, help="torch threads (1 avoids oversubscription on small machines)")
    return p.parse_args(argv)


class Features(nn.Module):
    """Every observation key -> one feature vector: a CNN per image ``(H, W, C)``, a linear layer
    per other key (flattened), their outputs summed. Inputs are scaled by the space's bounds."""

    def __init__(self, space: gym.spaces.Dict, dim: int = 64):
        super().__init__()
        self.keys = list(space.spaces)
        self.nets = nn.ModuleDict()
        self.scale: dict[str, float] = {}
        for k, sub in space.spaces.items():
            high = float(sub.high.max()) if np.isfinite(sub.high).all() else 1.0
            self.scale[k] = max(abs(high), 1e-6)
            if len(sub.shape) == 3:
                h, w, c = sub.shape
                cnn = nn.Sequential(nn.Conv2d(c, 16, 8, 4), nn.ReLU(), nn.Conv2d(16, 32, 4, 2), nn.ReLU(), nn.Flatten())
                with torch.no_grad():
                    n = cnn(torch.zeros(1, c, h, w)).shape[1]
                self.nets[k] = nn.Sequential(cnn, nn.Linear(n, dim), nn.ReLU())
            else:
                self.nets[k] = nn.Sequential(nn.Linear(int(np.prod(sub.shape)), dim), nn.ReLU())
        self.shapes = {k: tuple(sub.shape) for k, sub in space.spaces.items()}

    def forward(self, *xs: torch.Tensor) -> torch.Tensor:
        out = None
        for k, x in zip(self.keys, xs, strict=True):
            shape = self.shapes[k]
            lead = x.shape[: x.ndim - len(shape)]
            x = x.reshape(-1, *shape).float() / self.scale[k]
            f = self.nets[k](x.permute(0, 3, 1, 2) if len(shape) == 3 else x.reshape(x.shape[0], -1))
            out = f if out is None else out + f
        return out.reshape(*lead, -1)


class Head(nn.Module):
    def __init__(self, features: Features, out: int, dim: int = 64):
        super().__init__()
        self.features, self.out = features, nn.Linear(dim, out)

    def forward(self, *xs: torch.Tensor) -> torch.Tensor:
        return self.out(self.features(*xs))


def make_actor(features: Features, action_space: gym.Space, action_spec, keys: list[str]) -> ProbabilisticActor:
    """Categorical over ``Discrete`` actions, tanh-Gaussian in the bounds of ``Box`` actions."""
    if isinstance(action_space, gym.spaces.Discrete):
        net = TensorDictModule(Head(features, int(action_space.n)), in_keys=keys, out_keys=["logits"])
        return ProbabilisticActor(net, in_keys=["logits"], distribution_class=torch.distributions.Categorical,
                                  spec=action_spec, return_log_prob=True)
    n = int(np.prod(action_space.shape))
    net = TensorDictModule(_GaussianHead(Head(features, 2 * n)), in_keys=keys, out_keys=["loc", "scale"])
    return ProbabilisticActor(net, in_keys=["loc", "scale"], distribution_class=TanhNormal,
                              distribution_kwargs={"low": torch.as_tensor(action_space.low),
                                                   "high": torch.as_tensor(action_space.high)},
                              spec=action_spec, return_log_prob=True)


class _GaussianHead(nn.Module):
    """``head`` outputs ``2 * n`` numbers: the Gaussian's location and (softplus) scale."""

    def __init__(self, head: Head):
        super().__init__()
        self.head, self.split = head, NormalParamExtractor()

    def forward(self, *xs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.split(self.head(*xs))


def make_env(env_id: str, reward_spec: str, reward_batch: int, seed: int,
             env_kwargs: Mapping | None = None) -> tuple[GymWrapper, IntrinsicRewardWrapper]:
    """The SEMI env with its intrinsic reward, as a TorchRL env (integer actions for ``Discrete``)."""
    env = gym.make(env_id, **dict(env_kwargs or {}))
    reward = make_reward(reward_spec, env.observation_space, env.action_space, metadata=env.metadata,
                         batch_size=reward_batch, learning_starts=reward_batch, train_freq=reward_batch, seed=seed)
    wrapped = IntrinsicRewardWrapper(env, reward)
    return GymWrapper(wrapped, categorical_action_encoding=True), wrapped


def main(argv: Sequence[str] | None = None) -> dict[str, float]:
    """Train; returns a summary (frames, PPO updates, the reward's training rounds, mean reward,
    whether the policy learned)."""
    args = parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    env, wrapped = make_env(args.env_id, args.reward, args.reward_batch, args.seed, args.env_kwargs)
    env.set_seed(args.seed)
    space = wrapped.observation_space
    keys = list(space.spaces)
    features = Features(space)
    actor = make_actor(features, wrapped.action_space, env.action_spec, keys)
    critic = ValueOperator(Head(features, 1), in_keys=keys)
    advantage = GAE(gamma=0.99, lmbda=0.95, value_network=critic, average_gae=True)
    loss_fn = ClipPPOLoss(actor, critic, clip_epsilon=0.2, entropy_coeff=0.01)
    optim = torch.optim.Adam(loss_fn.parameters(), lr=args.lr)
    before = [p.detach().clone() for p in actor.parameters()]
    collector = Collector(env, actor, frames_per_batch=args.frames_per_batch, total_frames=args.total_frames,
                          auto_register_policy_transforms=False)
    frames, updates, rewards = 0, 0, []
    for data in collector:
        frames += data.numel()
        rewards.append(float(data["next", "reward"].mean()))
        with torch.no_grad():
            advantage(data)
        flat = data.reshape(-1)
        for _ in range(args.epochs):
            for idx in torch.randperm(flat.numel()).split(args.minibatch):
                losses = loss_fn(flat[idx])
                loss = losses["loss_objective"] + losses["loss_critic"] + losses["loss_entropy"]
                optim.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(loss_fn.parameters(), 0.5)
                optim.step()
                updates += 1
        collector.update_policy_weights_()
        print(f"frames {frames}: mean reward {rewards[-1]:+.3f}, reward updates {wrapped.reward.num_updates}")
    collector.shutdown()
    env.close()
    changed = any(not torch.equal(a, b.detach()) for a, b in zip(before, actor.parameters(), strict=True))
    return {"frames": frames, "ppo_updates": updates, "reward_updates": wrapped.reward.num_updates,
            "mean_reward": sum(rewards) / max(len(rewards), 1), "policy_changed": changed}


if __name__ == "__main__":
    main()
