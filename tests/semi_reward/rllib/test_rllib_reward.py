"""The RLlib integration's pieces without a Ray cluster: the policy module, the reward module and the
learner connector, on a small synthetic image + audio space (a local Learner, hand-made episodes)."""

from __future__ import annotations

import copy

import numpy as np
import pytest

pytest.importorskip("ray.rllib")
pytestmark = pytest.mark.rllib

import torch  # noqa: E402
from gymnasium import spaces  # noqa: E402
from ray.rllib.algorithms.ppo import PPOConfig  # noqa: E402
from ray.rllib.core import DEFAULT_MODULE_ID, Columns  # noqa: E402
from ray.rllib.env.single_agent_episode import SingleAgentEpisode  # noqa: E402
from ray.rllib.evaluation.postprocessing import Postprocessing  # noqa: E402

from semi_reward.nets.fusion import fuse, subset_masks  # noqa: E402
from semi_reward.rllib import (  # noqa: E402
    REWARD_MODULE_ID,
    IntrinsicRewardConnector,
    IntrinsicRewardModule,
    IntrinsicRewardPPOLearner,
    MultiModalPPOModule,
    multisensory_module_spec,
)

SPACE = spaces.Dict({"audio": spaces.Box(-1.0, 1.0, (256,), np.float32),
                     "image": spaces.Box(0, 255, (16, 16, 3), np.uint8)})
ACTIONS = spaces.Discrete(3)
SMALL = {"batch_size": 16, "learning_starts": 16, "train_freq": 16, "buffer_size": 256, "seed": 0}


def _episode(rng: np.random.Generator, length: int, terminated: bool = False) -> SingleAgentEpisode:
    obs = [{"audio": rng.uniform(-1, 1, 256).astype(np.float32),
            "image": rng.integers(0, 256, (16, 16, 3), dtype=np.uint8)} for _ in range(length + 1)]
    ep = SingleAgentEpisode(observations=obs, actions=[int(a) for a in rng.integers(0, 3, length)],
                            rewards=[0.0] * length, terminated=terminated, len_lookback_buffer=0,
                            observation_space=SPACE, action_space=ACTIONS)
    return ep.to_numpy()


def _episodes(seed: int = 0) -> list[SingleAgentEpisode]:
    rng = np.random.default_rng(seed)
    return [_episode(rng, 20, terminated=True), _episode(rng, 12)]


#: rewards that need other settings at this test's size (Noisy Agents clusters after 16 sounded steps)
OWN_KWARGS = {"noisy-agents": {"clusters": 2, "cluster_steps": 16}}


def _config(learner_class: type, reward: str = "semi-pa", **spec_kwargs) -> PPOConfig:
    spec = multisensory_module_spec(SPACE, ACTIONS, reward=reward, feature_dim=16,
                                    reward_kwargs={**SMALL, **OWN_KWARGS.get(reward, {})}, sync_every=64, **spec_kwargs)
    return (PPOConfig().environment(observation_space=SPACE, action_space=ACTIONS)
            .rl_module(rl_module_spec=spec).learners(learner_class=learner_class)
            .training(train_batch_size_per_learner=32, minibatch_size=16, num_epochs=1))


def _run_pipeline(learner, episodes):
    return learner._learner_connector(rl_module=learner.module, batch={}, episodes=episodes, shared_data={})


@pytest.fixture(scope="module")
def learner():
    torch.manual_seed(0)
    return _config(IntrinsicRewardPPOLearner).build_learner()


def test_policy_module_fuses_modalities_and_drops_them_only_in_training():
    module = MultiModalPPOModule(observation_space=SPACE, action_space=ACTIONS,
                                 model_config={"feature_dim": 16, "hidden": 32, "modality_dropout": 1.0})
    rng = np.random.default_rng(0)
    obs = {"audio": torch.as_tensor(rng.uniform(-1, 1, (6, 256)).astype(np.float32)),
           "image": torch.as_tensor(rng.integers(0, 256, (6, 16, 16, 3), dtype=np.uint8))}
    logits = module.forward_exploration({Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS]
    assert torch.equal(logits, module.forward_inference({Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS])
    # every sample of the train pass drew a subset: with 2 modalities, 2/3 of them lack one
    torch.manual_seed(0)
    train = module.forward_train({Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS]
    assert not torch.allclose(train, logits)
    # pi_r's view: one output per subset, the full set last, equal to the rollout's probabilities
    outs = module.subset_action_outputs(obs)
    assert outs.shape == (3, 6, 3)
    torch.testing.assert_close(outs[-1], torch.softmax(logits, -1))
    feats = module.modality_features(obs)
    audio_only = torch.softmax(module.pi(fuse(feats, subset_masks(2)[0])), -1)
    torch.testing.assert_close(outs[0], audio_only)
    assert module.compute_values({Columns.OBS: obs}).shape == (6,)


def test_the_bonus_reaches_the_rewards_and_the_advantages(learner):
    """Env rewards are all 0: every nonzero reward, value target and return comes from the connector."""
    plain = _config(IntrinsicRewardPPOLearner).build_learner()
    plain._learner_connector.remove(IntrinsicRewardConnector)  # the same Learner without the bonus
    plain.module[DEFAULT_MODULE_ID].load_state_dict(learner.module[DEFAULT_MODULE_ID].state_dict())
    episodes = _episodes()
    ours = _run_pipeline(learner, copy.deepcopy(episodes))[DEFAULT_MODULE_ID]
    theirs = _run_pipeline(plain, copy.deepcopy(episodes))[DEFAULT_MODULE_ID]
    mask = ours[Columns.LOSS_MASK].numpy()
    rewards = ours[Columns.REWARDS].numpy()
    assert mask.sum() == 32  # the 32 real transitions; one bootstrap step per episode besides
    assert np.all(rewards[~mask] == 0.0), "the bootstrap timestep must get no bonus"
    assert np.all(rewards[mask] != 0.0)
    assert np.all(theirs[Columns.REWARDS].numpy() == 0.0)
    # value targets are linear in the rewards: the bonus changed them
    diff = ours[Postprocessing.VALUE_TARGETS].numpy() - theirs[Postprocessing.VALUE_TARGETS].numpy()
    assert np.abs(diff[mask]).min() > 0
    assert not np.allclose(ours[Postprocessing.ADVANTAGES].numpy(), theirs[Postprocessing.ADVANTAGES].numpy())


def test_every_real_transition_is_scored_and_stored_once(learner):
    module = learner.module[REWARD_MODULE_ID].unwrapped()
    before = module.reward.num_observed
    _run_pipeline(learner, _episodes(seed=1))
    assert module.reward.num_observed - before == 32
    assert module.last_values["semi/observed"] == module.reward.num_observed
    for key in ("reward/perceptual", "reward/action", "reward/total", "reward/intrinsic_reward",
                "semi/alignment_accuracy", "normalizer/semi_scale"):
        assert np.isfinite(module.last_values[key]), key


def test_pi_r_is_the_lagged_policy(learner):
    module = learner.module[REWARD_MODULE_ID].unwrapped()
    policy = learner.module[DEFAULT_MODULE_ID].unwrapped()
    _run_pipeline(learner, _episodes(seed=2))
    for p, q in zip(module._lagged.parameters(), policy.parameters(), strict=True):
        assert torch.equal(p, q)
    with torch.no_grad():
        for p in policy.pi.parameters():
            p.add_(0.5)
    module._since_sync = 0
    _run_pipeline(learner, _episodes(seed=3))  # 32 < sync_every: pi_r keeps the old weights
    assert not torch.equal(next(module._lagged.pi.parameters()), next(policy.pi.parameters()))
    module._since_sync = module.sync_every
    _run_pipeline(learner, _episodes(seed=4))
    assert torch.equal(next(module._lagged.pi.parameters()), next(policy.pi.parameters()))


@pytest.mark.parametrize("reward", ["semi-pa", "rnd", "she", "noisy-agents", "e3b", "re3", "ride", "ngu", "pseudo-counts"])
def test_state_restores_the_same_rewards(reward):
    a = _config(IntrinsicRewardPPOLearner, reward=reward).build_learner()
    _run_pipeline(a, _episodes(seed=5))
    _run_pipeline(a, _episodes(seed=6))
    b = _config(IntrinsicRewardPPOLearner, reward=reward).build_learner()
    b.module.set_state(a.module.get_state())
    ra, rb = (m.module[REWARD_MODULE_ID].unwrapped() for m in (a, b))
    for _ in range(2):  # training continues identically (optimizer, RNG, buffer, normalizers, pi_r)
        episodes = _episodes(seed=7)
        out_a = ra.relabel(copy.deepcopy(episodes), a.module[DEFAULT_MODULE_ID].unwrapped())
        out_b = rb.relabel(copy.deepcopy(episodes), b.module[DEFAULT_MODULE_ID].unwrapped())
        np.testing.assert_array_equal(out_a, out_b)
    fresh = _config(IntrinsicRewardPPOLearner, reward=reward).build_learner().module[REWARD_MODULE_ID].unwrapped()
    assert not np.array_equal(fresh.relabel(copy.deepcopy(episodes), None, train=False), out_a)


def test_env_runners_get_no_reward_state(learner):
    module = learner.module[REWARD_MODULE_ID].unwrapped()
    assert module.get_state(inference_only=True) == {}
    assert module.get_state()["semi_reward_state"].nbytes > 0


def test_an_episodic_reward_follows_rllib_episodes():
    module = IntrinsicRewardModule(observation_space=SPACE, action_space=ACTIONS, learner_only=True,
                                   model_config={"reward": "e3b", "reward_kwargs": {**SMALL, "feature_dim": 16}})
    episodes = _episodes()
    begun = []
    memory = module.reward.memory
    real = memory.run
    memory.run = lambda eps, rows, begin, step: real(eps, rows, lambda i: begun.append(eps.ids[i]) or begin(i), step)
    module.relabel(episodes)
    assert set(memory) == {e.id_ for e in episodes}  # one stream per episode, keyed by its id
    assert begun == [e.id_ for e in episodes]  # each begun once, at its first row (t_started == 0)


def test_mixing_and_misuse():
    episodes = _episodes()
    for ep in episodes:
        ep.set_rewards(new_data=np.ones(len(ep), np.float32), at_indices=slice(0, len(ep)))
    module = IntrinsicRewardModule(observation_space=SPACE, action_space=ACTIONS, learner_only=True,
                                   model_config={"reward": "rnd", "reward_kwargs": {**SMALL, "feature_dim": 16},
                                                 "intrinsic_coef": 0.5, "extrinsic_coef": 2.0})
    r_int = module.relabel(episodes)
    got = np.concatenate([np.asarray(ep.get_rewards()) for ep in episodes])
    np.testing.assert_allclose(got, 0.5 * r_int + 2.0, rtol=1e-6)
    with pytest.raises(ValueError, match="model_config\\['reward'\\]"):
        IntrinsicRewardModule(observation_space=SPACE, action_space=ACTIONS, learner_only=True, model_config={})
    with pytest.raises(ValueError, match="both 0"):
        IntrinsicRewardModule(observation_space=SPACE, action_space=ACTIONS, learner_only=True,
                              model_config={"reward": "rnd", "intrinsic_coef": 0.0, "extrinsic_coef": 0.0})
    with pytest.raises(ValueError, match="this module holds"):
        module.set_state(_config(IntrinsicRewardPPOLearner).build_learner().module[REWARD_MODULE_ID].get_state())


def test_learner_refuses_a_spec_without_the_reward_module():
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    config = (PPOConfig().environment(observation_space=SPACE, action_space=ACTIONS).rl_module(rl_module_spec=RLModuleSpec(
        module_class=MultiModalPPOModule, observation_space=SPACE, action_space=ACTIONS,
        model_config={"feature_dim": 16})).learners(learner_class=IntrinsicRewardPPOLearner))
    with pytest.raises(ValueError, match="multisensory_module_spec"):
        config.build_learner()
