"""One reward call per wrapper step, with the numbers of ``score`` then ``observe``, for every reward kind.

A twin reward (same spec, same seed) is fed by hand, transition by transition, with ``score``
then ``observe`` on the valid rows only (the ``NEXT_STEP`` autoreset rows left out); the wrapped
reward must report the same components and end with the same trained model.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from _semi_reward_envs import GridAV

from semi_reward import (
    Episodes,
    IntrinsicReward,
    IntrinsicRewardWrapper,
    VectorIntrinsicRewardWrapper,
    make_reward,
)
from semi_reward.fused import FusedRound

SPECS = ["semi-p", "semi-pa", "icm", "icm-random", "disagreement", "rnd", "semi-pa+icm", "she", "she-prediction", "noisy-agents",
         "e3b", "re3", "ride", "ngu", "pseudo-counts", "pseudo-counts-episodic", "semi-pa+e3b"]
N_ENVS = 4
#: replay training every 8 transitions; "new": one minibatch of the step's 4 transitions per step,
#: the schedule on which the fused path applies
SCHEDULES = {
    "replay": {"batch_size": 8, "learning_starts": 8, "train_freq": 8},
    "new": {"batch_size": 4, "learning_starts": 4, "train_freq": 4, "train_on": "new"},
}
#: the rewards whose training pass on one minibatch scores as score() does
FUSES_EXACTLY = {"icm", "icm-random", "disagreement"}


def build(spec: str, schedule: str) -> IntrinsicReward:
    space, actions = GridAV().observation_space, GridAV().action_space
    kwargs = {"feature_dim": 16, "buffer_size": 200, "seed": 0, **SCHEDULES[schedule]}
    baselines = [t for t in spec.split("+") if not t.startswith("semi")]
    term_kwargs = {t: {"image_encoder": "semi"} for t in baselines}  # 16x16 images: below the nature CNN's 36
    return make_reward(spec, space, actions, term_kwargs=term_kwargs, **kwargs)


def nets_state(reward: IntrinsicReward) -> dict[str, torch.Tensor]:
    out = {}
    for name, _, term in reward.terms():
        out.update({f"{name}/{k}": v for k, v in term.nets.state_dict().items()})
    return out


def rows(obs: dict, idx: np.ndarray) -> dict:
    return {k: np.asarray(v)[idx] for k, v in obs.items()}


@pytest.mark.parametrize("schedule", list(SCHEDULES))
@pytest.mark.parametrize("spec", SPECS)
def test_wrapper_step_equals_score_then_observe(spec, schedule):
    reward, twin = build(spec, schedule), build(spec, schedule)
    fused = []
    for _, _, term in reward.terms():
        if not isinstance(term, FusedRound):  # SEMI: always score then observe
            continue
        real = term._fused_score_and_observe
        term._fused_score_and_observe = lambda *a, _real=real: (fused.append(1), _real(*a))[1]
    # episodes of 7 steps: NEXT_STEP fake transitions every 8th step of each env
    envs = gym.vector.SyncVectorEnv([lambda: GridAV(episode_length=7)] * N_ENVS)
    envs = VectorIntrinsicRewardWrapper(envs, reward, normalize=False)
    obs, _ = envs.reset(seed=0)
    rng = np.random.default_rng(0)
    prev_done = np.zeros(N_ENVS, dtype=bool)
    starts = np.ones(N_ENVS, dtype=bool)  # episodic rewards: the row after reset or the fake step begins an episode
    fake_rows = 0
    for _ in range(30):
        actions = rng.integers(0, 5, size=N_ENVS)
        next_obs, r, term, trunc, infos = envs.step(actions)
        idx = np.flatnonzero(~prev_done)
        fake_rows += N_ENVS - idx.size
        if idx.size:
            episodes = Episodes.of_envs(starts[idx], idx)
            ref = twin.score(rows(obs, idx), actions[idx], rows(next_obs, idx), episodes=episodes)
            twin.observe(rows(obs, idx), actions[idx], rows(next_obs, idx))
            for k, v in infos["reward_components"].items():
                np.testing.assert_allclose(v[idx], ref[k], rtol=1e-5, atol=1e-6, err_msg=k)
        for v in infos["reward_components"].values():
            assert not v[prev_done].any()  # the fake transition is not scored
        starts = prev_done.copy()
        obs, prev_done = next_obs, term | trunc
    assert fake_rows > 0
    assert reward.num_observed == twin.num_observed == 30 * N_ENVS - fake_rows
    mine, theirs = nets_state(reward), nets_state(twin)
    assert mine.keys() == theirs.keys()
    for k in mine:
        torch.testing.assert_close(mine[k], theirs[k], rtol=1e-5, atol=1e-6, msg=k)
    exact_terms = [t for t in spec.split("+") if t in FUSES_EXACTLY]
    assert bool(fused) == (schedule == "new" and bool(exact_terms))


def _wrapped(kind: str, reward: IntrinsicReward):
    """``(wrapped env, step(): one env step, the wrapper's stored O_t)`` for each wrapper kind."""
    if kind == "single":
        env = IntrinsicRewardWrapper(GridAV(), reward)
        env.reset(seed=0)
        return lambda: env.step(0), lambda: env._last_obs
    if kind == "vector":
        envs = VectorIntrinsicRewardWrapper(gym.vector.SyncVectorEnv([GridAV] * N_ENVS), reward)
        envs.reset(seed=0)
        return lambda: envs.step(np.zeros(N_ENVS, dtype=np.int64)), lambda: envs._last_obs
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from semi_reward.sb3 import VecIntrinsicReward

    venv = VecIntrinsicReward(DummyVecEnv([GridAV] * N_ENVS), reward)
    venv.reset()
    return lambda: venv.step(np.zeros(N_ENVS, dtype=np.int64)), lambda: venv._last_obs


@pytest.mark.parametrize("kind", ["single", "vector", "sb3"])
def test_one_validation_and_no_copy_per_step(kind):
    reward = build("semi-pa", "replay")
    calls = {"_validate": 0, "score": 0, "observe": 0}
    for name in calls:
        real = getattr(reward, name)

        def counted(*a, _real=real, _name=name, **k):
            calls[_name] += 1
            return _real(*a, **k)

        setattr(reward, name, counted)
    seen = []
    real_sao = reward.score_and_observe
    reward.score_and_observe = lambda o, a, n, **k: (seen.append(n), real_sao(o, a, n, **k))[1]
    step, last_obs = _wrapped(kind, reward)
    for i in range(1, 4):
        step()
        assert calls == {"_validate": i, "score": 0, "observe": 0} and len(seen) == i
        # every row valid: the reward got the wrapper's own arrays (the next O_t), not copies of them
        assert all(seen[-1][k] is last_obs()[k] for k in last_obs())
