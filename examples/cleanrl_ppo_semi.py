"""PPO with SEMI intrinsic rewards, single file, in the style of CleanRL (``ppo.py``).

Read it top to bottom: arguments, the env (a ``gymnasium.vector`` env wrapped with
``semi_reward.VectorIntrinsicRewardWrapper``, which scores every transition with SEMI and trains
SEMI online), the agent (one encoder per modality, mean fusion with modality dropout as in the
paper's Eq. 3, a 4-layer MLP actor and critic), the rollout, GAE, and the PPO update.

Gymnasium 1.x autoreset (``AutoresetMode.NEXT_STEP``, the default) is handled explicitly; CleanRL's
``final_info`` handling predates it. After a step that ends an episode, the env returns that
episode's final observation; the **next** ``step`` ignores the action, resets, and returns the
first observation of the new episode with reward 0. This script therefore:

* marks that step invalid (``valid[t] = not done[t-1]``) and leaves it out of the PPO loss (the
  intrinsic-reward wrapper leaves it out of scoring and training in the same way);
* bootstraps a truncated episode with the value of its real final observation, which NEXT_STEP
  conveniently stores as the observation of the invalid step (``values[t+1]``);
* never lets GAE flow across an episode end (``1 - done[t]``), and cuts the bootstrap only on
  ``terminated``, not on ``truncated``.

pi_r, the policy SEMI evaluates on every subset of modalities for its action incongruity, is the
agent itself, copied every ``--sync-every`` steps (the paper's lagged copy).

Usage::

    python examples/cleanrl_ppo_semi.py --env-id SEMI/Paddle-AV-v0 --total-timesteps 20000
    python examples/cleanrl_ppo_semi.py --env-id SEMI/FetchPush-RGBD-v0 --reward semi-pa
"""

from __future__ import annotations

import argparse
import copy
import time
from collections.abc import Sequence

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical, Normal

import semi_envs  # noqa: F401  (registers the SEMI/ ids)
import semi_reward
from semi_reward.nets.encoders import MultiModalEncoder
from semi_reward.nets.fusion import fuse, random_masks


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env-id", default="SEMI/Paddle-AV-v0")
    p.add_argument("--reward", default="semi-pa", help="reward spec for semi_reward.make_reward")
    p.add_argument("--total-timesteps", type=int, default=20_000)
    p.add_argument("--num-envs", type=int, default=4)
    p.add_argument("--num-steps", type=int, default=128, help="rollout length per env")
    p.add_argument("--learning-rate", type=float, default=2.5e-4)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--gae-lambda", type=float, default=0.95)
    p.add_argument("--num-minibatches", type=int, default=4)
    p.add_argument("--update-epochs", type=int, default=4)
    p.add_argument("--clip-coef", type=float, default=0.2)
    p.add_argument("--ent-coef", type=float, default=0.01)
    p.add_argument("--vf-coef", type=float, default=0.5)
    p.add_argument("--max-grad-norm", type=float, default=0.5)
    p.add_argument("--intrinsic-coef", type=float, default=1.0)
    p.add_argument("--extrinsic-coef", type=float, default=0.0, help="beta of the paper's Eq. 6")
    p.add_argument("--feature-dim", type=int, default=128)
    p.add_argument("--modality-dropout", type=float, default=0.25)
    p.add_argument("--sync-every", type=int, default=1024, help="steps between copies of the agent into pi_r")
    p.add_argument("--env-kwargs", default="{}", help="JSON object passed to gym.make")
    p.add_argument("--reward-kwargs", default="{}", help="JSON object passed to the reward")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--cuda", action="store_true")
    return p.parse_args(argv)


def mlp(sizes: Sequence[int], std_out: float) -> nn.Sequential:
    """Linear layers with Tanh in between, orthogonally initialised (CleanRL's layer_init)."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        layer = nn.Linear(a, b)
        last = i == len(sizes) - 2
        nn.init.orthogonal_(layer.weight, std_out if last else np.sqrt(2))
        nn.init.constant_(layer.bias, 0.0)
        layers += [layer] if last else [layer, nn.Tanh()]
    return nn.Sequential(*layers)


class Agent(nn.Module):
    """Per-modality encoders -> mean of the present features (Eq. 3) -> 4-layer MLP actor/critic."""

    def __init__(self, observation_space, action_space, modalities, feature_dim, modality_dropout):
        super().__init__()
        self.keys = list(modalities)
        self.encoder = MultiModalEncoder(observation_space, modalities, feature_dim)
        self.modality_dropout = modality_dropout
        self.continuous = isinstance(action_space, gym.spaces.Box)
        n_out = int(np.prod(action_space.shape)) if self.continuous else int(action_space.n)
        self.actor = mlp([feature_dim, 256, 256, 256, n_out], std_out=0.01)
        self.critic = mlp([feature_dim, 256, 256, 256, 1], std_out=1.0)
        if self.continuous:
            self.actor_logstd = nn.Parameter(torch.zeros(n_out))
            self.register_buffer("low", torch.as_tensor(action_space.low, dtype=torch.float32))
            self.register_buffer("high", torch.as_tensor(action_space.high, dtype=torch.float32))

    def fused(self, obs, mask=None):
        feats = self.encoder.stacked(obs)  # (B, M, F)
        b, m = feats.shape[:2]
        if mask is None:
            mask = torch.ones(b, m, dtype=torch.bool, device=feats.device)
            if self.training and self.modality_dropout > 0:  # modality dropout, in the update only
                drop = torch.rand(b, device=feats.device) < self.modality_dropout
                mask[drop] = random_masks(int(drop.sum()), m, device=feats.device)
        return fuse(feats, mask)

    def get_value(self, obs):
        return self.critic(self.fused(obs)).squeeze(-1)

    def dist(self, z):
        out = self.actor(z)
        if self.continuous:
            return Normal(out, self.actor_logstd.exp().expand_as(out))
        return Categorical(logits=out)

    def get_action_and_value(self, obs, action=None):
        z = self.fused(obs)
        dist = self.dist(z)
        if action is None:
            action = dist.sample()
        logprob, entropy = dist.log_prob(action), dist.entropy()
        if self.continuous:
            logprob, entropy = logprob.sum(-1), entropy.sum(-1)
        return action, logprob, entropy, self.critic(z).squeeze(-1)

    def pi_r(self, obs, mask):
        """SEMI's policy hook: mean action (clipped) or action probabilities on a modality subset."""
        dist = self.dist(self.fused(obs, mask.to(torch.bool)))
        if self.continuous:
            return torch.maximum(torch.minimum(dist.mean, self.high), self.low)
        return dist.probs


def main(argv: Sequence[str] | None = None) -> dict[str, float]:
    import json

    args = parse_args(argv)
    batch_size = args.num_envs * args.num_steps
    minibatch_size = batch_size // args.num_minibatches
    num_iterations = args.total_timesteps // batch_size
    rng = np.random.default_rng(args.seed)
    torch.manual_seed(args.seed)
    device = torch.device("cuda" if args.cuda and torch.cuda.is_available() else "cpu")

    # -- env: vector env -> episode statistics (env reward) -> intrinsic reward ---------------------
    env_kwargs = json.loads(args.env_kwargs)
    envs = gym.vector.SyncVectorEnv(
        [lambda: gym.make(args.env_id, **env_kwargs) for _ in range(args.num_envs)],
        autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP,
    )
    envs = gym.wrappers.vector.RecordEpisodeStatistics(envs)  # below the reward wrapper: env's own return
    obs_space, act_space = envs.single_observation_space, envs.single_action_space
    modalities = semi_reward.modalities.resolve_modalities(obs_space, metadata=envs.metadata)
    reward = semi_reward.make_reward(args.reward, obs_space, act_space, modalities=modalities,
                         feature_dim=args.feature_dim, seed=args.seed, device=str(device),
                         **json.loads(args.reward_kwargs))
    envs = semi_reward.VectorIntrinsicRewardWrapper(
        envs, reward, intrinsic_coef=args.intrinsic_coef, extrinsic_coef=args.extrinsic_coef, gamma=args.gamma
    )

    agent = Agent(obs_space, act_space, modalities, args.feature_dim, args.modality_dropout).to(device)
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)

    # pi_r: a frozen copy of the agent, refreshed every --sync-every steps, handed to every SEMI term.
    pi_r = copy.deepcopy(agent).eval().requires_grad_(False)
    semi_terms = [term for _, _, term in reward.terms() if hasattr(term, "set_policy")]
    for term in semi_terms:
        order = [agent.keys.index(k) for k in term.modality_keys]  # SEMI's mask order -> agent's
        term.set_policy(lambda obs, mask, order=order: pi_r.pi_r(obs, _reorder(mask, order, len(agent.keys))))

    # -- storage (num_steps, num_envs, ...) --------------------------------------------------------
    obs = {k: torch.zeros((args.num_steps, args.num_envs, *obs_space[k].shape),
                          dtype=torch.as_tensor(obs_space[k].sample()).dtype, device=device) for k in agent.keys}
    actions = torch.zeros((args.num_steps, args.num_envs, *act_space.shape), device=device,
                          dtype=torch.float32 if agent.continuous else torch.long)
    logprobs, rewards, values = (torch.zeros((args.num_steps, args.num_envs), device=device) for _ in range(3))
    terminateds, dones, valid = (torch.zeros((args.num_steps, args.num_envs), device=device) for _ in range(3))

    def to_torch(o):
        return {k: torch.as_tensor(o[k], device=device) for k in agent.keys}

    global_step, last_sync, start = 0, 0, time.time()
    next_obs_np, _ = envs.reset(seed=args.seed)
    next_obs = to_torch(next_obs_np)
    next_done = torch.zeros(args.num_envs, device=device)  # the previous step ended an episode
    touched = np.zeros(args.num_envs, dtype=bool)  # Fetch: did the gripper touch the object?
    stats: dict[str, float] = {}

    for iteration in range(1, num_iterations + 1):
        ep_returns, ep_touched, components = [], [], {}
        agent.eval()  # rollouts act on all modalities; dropout is for the update
        for step in range(args.num_steps):
            global_step += args.num_envs
            for k in agent.keys:
                obs[k][step] = next_obs[k]
            valid[step] = 1.0 - next_done  # NEXT_STEP: after a done, this step only resets the env

            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(next_obs)
            actions[step], logprobs[step], values[step] = action, logprob, value

            env_action = action.cpu().numpy()
            if agent.continuous:
                env_action = np.clip(env_action, act_space.low, act_space.high)
            next_obs_np, reward_np, terminated, truncated, infos = envs.step(env_action)
            done = np.logical_or(terminated, truncated)
            rewards[step] = torch.as_tensor(reward_np, device=device, dtype=torch.float32)
            terminateds[step] = torch.as_tensor(terminated, device=device, dtype=torch.float32)
            dones[step] = torch.as_tensor(done, device=device, dtype=torch.float32)
            next_obs, next_done = to_torch(next_obs_np), dones[step]

            # bookkeeping: env's own episode return, Fetch interaction rate, reward components
            if "interaction" in infos:
                touched |= np.asarray(infos["interaction"], dtype=bool) & (valid[step].cpu().numpy() > 0)
            for i in np.flatnonzero(done):
                if "episode" in infos:
                    ep_returns.append(float(infos["episode"]["r"][i]))
                ep_touched.append(float(touched[i]))
                touched[i] = False
            is_valid = valid[step].cpu().numpy() > 0
            for name, value_np in infos.get("reward_components", {}).items():
                components.setdefault(name, []).extend(np.asarray(value_np)[is_valid].tolist())

            if semi_terms and global_step - last_sync >= args.sync_every:  # pi_r <- pi
                pi_r.load_state_dict(agent.state_dict())
                last_sync = global_step

        # -- GAE, respecting episode ends and the invalid autoreset steps -------------------------
        with torch.no_grad():
            next_value = agent.get_value(next_obs)
            advantages = torch.zeros_like(rewards)
            lastgaelam = torch.zeros(args.num_envs, device=device)
            for t in reversed(range(args.num_steps)):
                nextvalues = next_value if t == args.num_steps - 1 else values[t + 1]
                # values[t + 1] after a done is V(final observation): the right bootstrap for truncation
                delta = rewards[t] + args.gamma * nextvalues * (1.0 - terminateds[t]) - values[t]
                lastgaelam = delta + args.gamma * args.gae_lambda * (1.0 - dones[t]) * lastgaelam
                lastgaelam = lastgaelam * valid[t]  # the autoreset step carries nothing backwards
                advantages[t] = lastgaelam
            returns = advantages + values

        # -- flatten and keep only valid transitions ---------------------------------------------
        keep = valid.reshape(-1) > 0
        b_obs = {k: v.reshape(-1, *v.shape[2:])[keep] for k, v in obs.items()}
        b_actions = actions.reshape(-1, *actions.shape[2:])[keep]
        b_logprobs, b_advantages = logprobs.reshape(-1)[keep], advantages.reshape(-1)[keep]
        b_returns, b_values = returns.reshape(-1)[keep], values.reshape(-1)[keep]
        n_valid = int(keep.sum())

        # -- PPO update ---------------------------------------------------------------------------
        agent.train()
        clipfracs = []
        for _epoch in range(args.update_epochs):
            b_inds = rng.permutation(n_valid)
            for start_i in range(0, n_valid, minibatch_size):
                mb = torch.as_tensor(b_inds[start_i : start_i + minibatch_size], device=device)
                _, newlogprob, entropy, newvalue = agent.get_action_and_value(
                    {k: v[mb] for k, v in b_obs.items()}, b_actions[mb]
                )
                logratio = newlogprob - b_logprobs[mb]
                ratio = logratio.exp()
                with torch.no_grad():
                    approx_kl = ((ratio - 1) - logratio).mean()
                    clipfracs.append(((ratio - 1.0).abs() > args.clip_coef).float().mean().item())
                mb_adv = b_advantages[mb]
                mb_adv = (mb_adv - mb_adv.mean()) / (mb_adv.std() + 1e-8) if len(mb) > 1 else mb_adv
                pg_loss = torch.max(-mb_adv * ratio,
                                    -mb_adv * torch.clamp(ratio, 1 - args.clip_coef, 1 + args.clip_coef)).mean()
                v_clipped = b_values[mb] + torch.clamp(newvalue - b_values[mb], -args.clip_coef, args.clip_coef)
                v_loss = 0.5 * torch.max((newvalue - b_returns[mb]) ** 2, (v_clipped - b_returns[mb]) ** 2).mean()
                loss = pg_loss - args.ent_coef * entropy.mean() + args.vf_coef * v_loss
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                optimizer.step()

        # -- report -------------------------------------------------------------------------------
        stats = {
            "iteration": iteration,
            "global_step": global_step,
            "sps": global_step / (time.time() - start),
            "valid_fraction": n_valid / batch_size,
            "episodes": len(ep_touched),
            "extrinsic_return": float(np.mean(ep_returns)) if ep_returns else float("nan"),
            "interaction_rate": float(np.mean(ep_touched)) if ep_touched and "interaction" in infos else float("nan"),
            "value_loss": v_loss.item(),
            "policy_loss": pg_loss.item(),
            "approx_kl": approx_kl.item(),
            "clipfrac": float(np.mean(clipfracs)),
            **{f"reward/{k}": float(np.mean(v)) for k, v in components.items() if v},
            **{k: float(v) for k, v in envs.metrics.items()},
        }
        print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in stats.items()), flush=True)

    envs.close()
    return stats


def _reorder(mask: torch.Tensor, order: list[int], m: int) -> torch.Tensor:
    """A mask in SEMI's modality order -> the same subset in the agent's order."""
    out = torch.zeros(m, dtype=torch.bool, device=mask.device)
    out[order] = mask.to(torch.bool)
    return out


if __name__ == "__main__":
    main()
