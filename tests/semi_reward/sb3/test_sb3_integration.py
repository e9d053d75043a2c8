"""SB3 integration: MultiModalExtractor, PolicySyncCallback (pi_r = lagged copy), RewardLoggerCallback."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from gymnasium import spaces

pytest.importorskip("stable_baselines3")

import gymnasium as gym  # noqa: E402
from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback, CallbackList  # noqa: E402
from stable_baselines3.common.logger import configure  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnvWrapper, VecMonitor  # noqa: E402

from semi_reward.base import IntrinsicReward  # noqa: E402
from semi_reward.sb3.callbacks import (  # noqa: E402
    PolicySyncCallback,
    RewardLoggerCallback,
    find_intrinsic_wrapper,
    lagged_policy_fn,
)
from semi_reward.sb3.extractor import MultiModalExtractor, multimodal_policy_kwargs  # noqa: E402

MODALITIES = {"image": "image", "audio": "audio"}
IMG = (32, 32, 3)
AUDIO = 256


class AVEnv(gym.Env):
    """Tiny image + audio env: a bright square whose position is also encoded as a tone."""

    metadata = {"modalities": MODALITIES, "render_modes": []}

    def __init__(self, continuous: bool = False, horizon: int = 16) -> None:
        self.observation_space = spaces.Dict(
            {"image": spaces.Box(0, 255, IMG, np.uint8), "audio": spaces.Box(-1.0, 1.0, (AUDIO,), np.float32)}
        )
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32) if continuous else spaces.Discrete(3)
        self.horizon = horizon
        self.pos = 0

    def _obs(self) -> dict[str, np.ndarray]:
        img = np.zeros(IMG, np.uint8)
        img[self.pos : self.pos + 4, self.pos : self.pos + 4] = 255
        t = np.arange(AUDIO, dtype=np.float32)
        audio = 0.5 * np.sin(2 * np.pi * (4 + self.pos) * t / AUDIO).astype(np.float32)
        return {"image": img, "audio": audio}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos, self.t = int(self.np_random.integers(0, 28)), 0
        return self._obs(), {}

    def step(self, action):
        move = int(np.sign(np.asarray(action).reshape(-1)[0])) if np.ndim(action) else int(action) - 1
        self.pos = int(np.clip(self.pos + move, 0, 28))
        self.t += 1
        return self._obs(), float(self.pos == 28), False, self.t >= self.horizon, {"interaction": self.pos == 28}


def _venv(n: int = 2, continuous: bool = False) -> VecMonitor:
    venv = DummyVecEnv([lambda: AVEnv(continuous)] * n)
    venv.seed(0)
    return VecMonitor(venv)


def _ppo(venv, **kw) -> PPO:
    return PPO("MultiInputPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu",
               policy_kwargs=multimodal_policy_kwargs(MODALITIES, feature_dim=16, net_arch=[32]), **kw)


def _raw_batch(b: int, seed: int = 0) -> dict[str, np.ndarray]:
    env = AVEnv()
    obs = [env.reset(seed=seed + i)[0] for i in range(b)]
    return {k: np.stack([o[k] for o in obs]) for k in MODALITIES}


# -- extractor -------------------------------------------------------------------------------


def _extractor(**kw) -> MultiModalExtractor:
    space = AVEnv().observation_space
    torch.manual_seed(0)
    return MultiModalExtractor(space, MODALITIES, feature_dim=16, normalized_images=False, **kw)


def test_extractor_fuses_the_mean_of_present_modalities():
    ext = _extractor().eval()
    obs = {k: torch.as_tensor(v) for k, v in _raw_batch(5).items()}
    per = ext.modality_features(obs)  # (B, M, F) in modality_keys order
    assert per.shape == (5, 2, 16)
    with torch.no_grad():
        assert torch.allclose(ext(obs), per.mean(1), atol=1e-6)
        for i, key in enumerate(ext.modality_keys):
            with ext.modality_mask([key]):
                assert torch.allclose(ext(obs), per[:, i], atol=1e-6)
        assert torch.allclose(ext(obs), per.mean(1), atol=1e-6)  # mask restored on exit


def test_extractor_undoes_sb3_transpose_and_normalisation():
    """Fed SB3's channels-first, /255 images it computes exactly what it computes on env-layout ones."""
    raw = _raw_batch(4)
    hwc = _extractor().eval()
    chw_space = spaces.Dict({"image": spaces.Box(0, 255, (3, 32, 32), np.uint8), "audio": AVEnv().observation_space["audio"]})
    torch.manual_seed(0)
    chw = MultiModalExtractor(chw_space, MODALITIES, feature_dim=16, normalized_images=True).eval()
    chw.load_state_dict(hwc.state_dict())
    sb3_obs = {"image": torch.as_tensor(raw["image"]).permute(0, 3, 1, 2).float() / 255.0,
               "audio": torch.as_tensor(raw["audio"])}
    with torch.no_grad():
        expected = hwc({k: torch.as_tensor(v).float() for k, v in raw.items()})
        assert torch.allclose(chw(sb3_obs), expected, atol=1e-5)


def test_modality_dropout_only_in_training_mode():
    ext = _extractor(modality_dropout=1.0)
    obs = {k: torch.as_tensor(v).float() for k, v in _raw_batch(64).items()}
    with torch.no_grad():
        per = ext.modality_features(obs)
        candidates = torch.stack([per[:, 0], per[:, 1], per.mean(1)], dim=1)  # the 3 subsets
        ext.train()
        out = ext(obs)
        err = (candidates - out[:, None]).abs().amax(-1)  # (B, 3)
        assert bool((err.min(1).values < 1e-5).all()), "each sample must be one of the 2^M - 1 fusions"
        chosen = err.argmin(1)
        assert len(set(chosen.tolist())) == 3, "all three subsets should occur in 64 samples"
        ext.eval()
        assert torch.allclose(ext(obs), per.mean(1), atol=1e-6)
        ext.train()
        with ext.modality_mask(["audio"]):  # an explicit mask overrides dropout
            assert torch.allclose(ext(obs), per[:, ext.modality_keys.index("audio")], atol=1e-6)


@given(batch=st.integers(1, 6), p=st.floats(0.0, 1.0))
def test_extractor_shapes_any_batch(batch, p):
    ext = _extractor(modality_dropout=p).train()
    obs = {k: torch.as_tensor(v).float() for k, v in _raw_batch(batch).items()}
    with torch.no_grad():
        out = ext(obs)
    assert out.shape == (batch, 16) and bool(torch.isfinite(out).all())


def test_extractor_bad_masks_and_arguments():
    ext = _extractor()
    with pytest.raises(ValueError, match="at least one"):
        ext.set_modality_mask([False, False])
    with pytest.raises(ValueError, match="shape"):
        ext.set_modality_mask([True, False, True])
    with pytest.raises(KeyError, match="Unknown modality"):
        ext.set_modality_mask(["video"])
    with pytest.raises(TypeError, match="list of keys"):
        ext.set_modality_mask("audio")
    with pytest.raises(ValueError, match="probability"):
        _extractor(modality_dropout=1.5)
    with pytest.raises(TypeError, match="Dict observation space"):
        MultiModalExtractor(spaces.Box(0, 1, (4,)))


def test_ppo_trains_with_extractor_and_predicts():
    model = _ppo(_venv())
    assert isinstance(model.policy.features_extractor, MultiModalExtractor)
    assert model.policy.features_extractor._channels_first == ("image",)  # SB3 transposed it
    model.learn(64)
    action, _ = model.predict(AVEnv().reset(seed=1)[0], deterministic=True)
    assert AVEnv().action_space.contains(int(action))


# -- pi_r: the lagged policy -----------------------------------------------------------------


class RecordingReward(IntrinsicReward):
    """Minimal reward with SEMI's policy hook: its 'action' component is Eq. 4 on the given pi_r."""

    name = "recording"
    component_names = ("action",)
    score_fields = ("next_obs",)

    def __init__(self, observation_space, action_space, **kwargs):
        super().__init__(observation_space, action_space, **kwargs)
        with self.seeded():
            self.nets["w"] = torch.nn.Linear(1, 1)
        self.setup_optimizer()
        self.policy_fn = None
        self.sync_every = 48

    def set_policy(self, fn):
        self.policy_fn = fn

    def _score(self, obs, actions, next_obs):
        from semi_reward.nets.fusion import subset_masks

        outs = torch.stack([self.policy_fn(next_obs, m) for m in subset_masks(len(self.modality_keys))])
        return {"action": (outs - outs.mean(0)).pow(2).sum(-1).mean(0)}

    def _loss(self, batch):
        loss = self.nets["w"].weight.pow(2).sum()
        return loss, {"loss": float(loss)}


def _policy_out(policy, obs: dict[str, np.ndarray]) -> torch.Tensor:
    policy.set_training_mode(False)  # SB3 leaves it in training mode (dropout) after train()
    with torch.no_grad():
        t, _ = policy.obs_to_tensor({k: v for k, v in obs.items()})
        return policy.get_distribution(t).distribution.probs


def test_lagged_policy_fn_matches_the_agent_and_masks_change_it():
    venv = _venv()
    model = _ppo(venv)
    fn = lagged_policy_fn(model.policy, ("image", "audio"))
    raw = _raw_batch(6)
    full = fn({k: torch.as_tensor(v) for k, v in raw.items()}, torch.tensor([True, True]))
    assert full.shape == (6, 3)
    assert torch.allclose(full.sum(-1), torch.ones(6), atol=1e-5)
    assert torch.allclose(full, _policy_out(model.policy, raw), atol=1e-5)  # HWC raw -> SB3 layout
    batch = {k: torch.as_tensor(v) for k, v in raw.items()}
    image_only = fn(batch, torch.tensor([True, False]))
    assert not torch.allclose(full, image_only, atol=1e-6)
    # Same as the agent's own forward pass with the extractor's mask on the image alone.
    ext = model.policy.features_extractor
    with ext.modality_mask(["image"]):
        expected = _policy_out(model.policy, raw)
    assert torch.allclose(image_only, expected, atol=1e-5)
    assert ext._mask is None  # mask never leaks into the agent
    # Features are cached per batch: an in-place change or a new batch is seen.
    batch["image"][:] = 0
    assert torch.allclose(fn(batch, torch.tensor([True, True])), _policy_out(model.policy, {**raw, "image": batch["image"].numpy()}), atol=1e-5)
    other = {k: torch.as_tensor(v) for k, v in _raw_batch(6, seed=50).items()}
    assert torch.allclose(fn(other, torch.tensor([False, True])), fn(dict(other), torch.tensor([False, True])))
    with pytest.raises(ValueError, match="non-empty"):
        fn(other, torch.tensor([False, False]))


def test_lagged_policy_fn_continuous_gives_clipped_mean():
    model = _ppo(_venv(continuous=True))
    fn = lagged_policy_fn(model.policy, ("audio", "image"))
    out = fn({k: torch.as_tensor(v) for k, v in _raw_batch(3).items()}, torch.tensor([True, True]))
    assert out.shape == (3, 2) and bool((out.abs() <= 1.0).all())


def test_lagged_policy_fn_rejects_policies_that_cannot_drop_modalities():
    with pytest.raises(TypeError, match="MultiModalExtractor"):  # e.g. SB3's CombinedExtractor policy
        lagged_policy_fn(torch.nn.Sequential(torch.nn.Linear(2, 2)), ("image", "audio"))
    with pytest.raises(ValueError, match="differ"):
        lagged_policy_fn(_ppo(_venv()).policy, ("image", "depth"))


class _Probe(BaseCallback):
    """After every PPO update, check pi_r against the agent's policy at the last sync."""

    def __init__(self, sync: PolicySyncCallback, reward: RecordingReward, raw) -> None:
        super().__init__()
        self.sync, self.reward, self.raw = sync, reward, raw
        self.snapshots: list[tuple[int, torch.Tensor, torch.Tensor]] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        obs = {k: torch.as_tensor(v) for k, v in self.raw.items()}
        pi_r = self.reward.policy_fn(obs, torch.tensor([True, True]))
        self.snapshots.append((self.sync.n_syncs, pi_r, _policy_out(self.model.policy, self.raw)))


def test_policy_sync_callback_hands_a_lagged_copy():
    venv = _venv()
    reward = RecordingReward(venv.observation_space, venv.action_space, modalities=MODALITIES)
    model = _ppo(venv, learning_rate=3e-3)
    sync = PolicySyncCallback(reward=reward)
    raw = _raw_batch(4)
    probe = _Probe(sync, reward, raw)
    model.learn(64 * 4, callback=CallbackList([sync, probe]))  # 4 iterations of 64 steps
    assert sync.sync_every == 48  # taken from the reward
    assert reward.policy_fn is not None
    # Syncs at start and whenever 48 more steps have passed: at 0, 48, 96, ... 240 -> 6 syncs.
    assert sync.n_syncs == 6
    # The copy is frozen between syncs and separate from the agent.
    copy_params = list(sync._copy.parameters())
    assert all(not p.requires_grad for p in copy_params)
    assert copy_params[0].data_ptr() != next(model.policy.parameters()).data_ptr()
    # Right after the training start, pi_r equals the agent (same parameters).
    _, pi_r0, agent0 = probe.snapshots[0]
    assert torch.allclose(pi_r0, agent0, atol=1e-6)
    # Later the agent trains on but pi_r lags: they differ at rollout start (last sync was before train()).
    _, pi_r_last, agent_last = probe.snapshots[-1]
    assert not torch.allclose(pi_r_last, agent_last, atol=1e-7)
    # A manual sync makes them equal again.
    sync.sync()
    obs = {k: torch.as_tensor(v) for k, v in raw.items()}
    assert torch.allclose(reward.policy_fn(obs, torch.tensor([True, True])), _policy_out(model.policy, raw), atol=1e-6)
    # Action incongruity (Eq. 4) through the hook is finite and non-negative.
    scores = reward.score(None, None, raw)
    assert scores["action"].shape == (4,) and bool((scores["action"] >= 0).all())


def test_policy_sync_callback_errors():
    with pytest.raises(ValueError, match="positive"):
        PolicySyncCallback(sync_every=0)
    model = _ppo(_venv())
    with pytest.raises(ValueError, match="No intrinsic-reward wrapper"):
        model.learn(32, callback=PolicySyncCallback())


# -- logging ---------------------------------------------------------------------------------


class _InfoWrapper(VecEnvWrapper):
    """Puts the documented reward info keys into every info, with known values."""

    def __init__(self, venv, reward):
        super().__init__(venv)
        self.reward = reward
        self.t = 0

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        obs, rew, dones, infos = self.venv.step_wait()
        self.t += 1
        for info in infos:
            info["intrinsic_reward"] = 2.0
            info["extrinsic_reward"] = 0.5
            info["reward_components"] = {"perceptual": 1.0, "action": float(self.t % 2)}
        return obs, rew, dones, infos

    @property
    def metrics(self):
        return {"recording/alignment_accuracy": 0.75}


def test_reward_logger_records_components_and_metrics(tmp_path):
    venv = _venv()
    reward = RecordingReward(venv.observation_space, venv.action_space, modalities=MODALITIES)
    wrapped = _InfoWrapper(venv, reward)
    assert find_intrinsic_wrapper(wrapped) is wrapped
    model = _ppo(wrapped)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    logger_cb = RewardLoggerCallback()
    model.learn(64, callback=logger_cb)
    values = logger_cb.last_values
    assert values["reward/intrinsic_reward"] == pytest.approx(2.0)
    assert values["reward/extrinsic_reward"] == pytest.approx(0.5)
    assert values["reward/perceptual"] == pytest.approx(1.0)
    assert values["reward/action"] == pytest.approx(0.5)
    assert values["recording/alignment_accuracy"] == pytest.approx(0.75)
    import csv

    rows = list(csv.DictReader((tmp_path / "progress.csv").open()))
    assert float(rows[-1]["reward/perceptual"]) == pytest.approx(1.0)
    assert float(rows[-1]["recording/alignment_accuracy"]) == pytest.approx(0.75)


def test_extractor_survives_sb3_orthogonal_init_of_channels_last_convs():
    """SB3's ortho_init calls nn.init.orthogonal_ (needs contiguous weights) through apply()."""
    from functools import partial

    from stable_baselines3.common.policies import BasePolicy

    ext = _extractor()
    convs = [m for m in ext.modules() if isinstance(m, torch.nn.Conv2d)]
    for m in convs:
        m.to(memory_format=torch.channels_last)
    params = [id(p) for p in ext.parameters()]
    ext.apply(partial(BasePolicy.init_weights, gain=1.0))
    assert [id(p) for p in ext.parameters()] == params  # same Parameter objects (optimizer-safe)
    for m in convs:
        assert m.weight.is_contiguous(memory_format=torch.channels_last)
        w = m.weight.detach().reshape(m.weight.shape[0], -1)
        rows, cols = w.shape
        gram = w @ w.T if rows <= cols else w.T @ w
        assert torch.allclose(gram, torch.eye(min(rows, cols)), atol=1e-4)  # orthogonal init applied


def test_reward_logger_reaches_tensorboard(tmp_path):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    venv = _venv()
    reward = RecordingReward(venv.observation_space, venv.action_space, modalities=MODALITIES)
    model = _ppo(_InfoWrapper(venv, reward), tensorboard_log=str(tmp_path))
    model.learn(64, callback=RewardLoggerCallback())
    runs = [p for p in tmp_path.iterdir() if p.is_dir()]
    acc = EventAccumulator(str(runs[0]))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"reward/perceptual", "reward/action", "recording/alignment_accuracy"} <= tags
    assert acc.Scalars("reward/perceptual")[-1].value == pytest.approx(1.0)


def test_vecnormalize_above_the_reward_wrapper_leaves_the_reward_its_own_spaces():
    """SB3's VecNormalize rewrites the env's Dict space to float32 in place; the reward sees the env's uint8 data."""
    from stable_baselines3.common.vec_env import VecNormalize

    from semi_reward import make_reward
    from semi_reward.sb3 import VecIntrinsicReward

    venv = _venv()
    reward = make_reward("icm", venv.observation_space, venv.action_space, modalities=MODALITIES, seed=0)
    wrapped = VecNormalize(VecIntrinsicReward(venv, reward))
    wrapped.reset()
    for _ in range(5):
        _, r, _, _ = wrapped.step(np.array([wrapped.action_space.sample() for _ in range(2)]))
        assert np.all(np.isfinite(r))
    assert venv.observation_space["image"].dtype == np.float32  # what VecNormalize did to the env's space
    assert reward.observation_space["image"].dtype == np.uint8


def test_sb3_wrapper_refuses_to_step_after_close():
    from semi_reward import make_reward
    from semi_reward.sb3 import VecIntrinsicReward

    venv = _venv()
    wrapped = VecIntrinsicReward(venv, make_reward("icm", venv.observation_space, venv.action_space,
                                                   modalities=MODALITIES, seed=0))
    wrapped.reset()
    wrapped.close()
    with pytest.raises(RuntimeError, match=r"after close\(\)"):
        wrapped.step(np.array([0, 1]))


@pytest.mark.parametrize("algo", ["dqn", "sac"])
def test_off_policy_agents_with_the_extractor_and_the_lagged_policy(algo):
    """DQN (pi_r: softmax of Q) and SAC (pi_r: tanh of the actor's mean) with the project's extractor."""
    from stable_baselines3 import DQN, SAC

    from semi_reward import make_reward
    from semi_reward.sb3 import VecIntrinsicReward

    venv = _venv(continuous=algo == "sac")
    reward = make_reward("semi-pa", venv.observation_space, venv.action_space, modalities=MODALITIES, seed=0,
                         feature_dim=16, batch_size=32, learning_starts=32, train_freq=32)
    wrapped = VecIntrinsicReward(venv, reward)
    cls = {"dqn": DQN, "sac": SAC}[algo]
    kw = {"learning_starts": 32, "buffer_size": 512, "batch_size": 32, "seed": 0, "device": "cpu"}
    model = cls("MultiInputPolicy", wrapped, policy_kwargs=multimodal_policy_kwargs(
        MODALITIES, feature_dim=16, net_arch=None, algorithm=algo), **kw)
    sync = PolicySyncCallback(sync_every=64)
    model.learn(200, callback=sync)
    assert sync.n_syncs >= 3
    obs = {k: torch.as_tensor(v) for k, v in _raw_batch(6).items()}
    fn = reward.policy
    outs = [fn(obs, torch.tensor(m)) for m in ([True, True], [True, False], [False, True])]
    if algo == "dqn":
        assert outs[0].shape == (6, 3) and torch.allclose(outs[0].sum(-1), torch.ones(6), atol=1e-5)
    else:
        assert outs[0].shape == (6, 2) and outs[0].abs().max() <= 1.0
    assert not torch.allclose(outs[1], outs[2])  # the modality subsets give different actions: r^a is not 0
    scores = reward.score(_raw_batch(6), np.zeros((6, *venv.action_space.shape), venv.action_space.dtype)
                          if algo == "sac" else np.zeros(6, np.int64), _raw_batch(6, seed=7))
    assert np.all(scores["action"] > 0)
    wrapped.close()


def test_policy_sync_copies_a_gsde_policy():
    """gSDE keeps its last noise draws (non-leaf tensors) on the action distribution; the copy skips them."""
    from semi_reward import SEMI

    venv = _venv(continuous=True)
    reward = SEMI(venv.observation_space, venv.action_space, modalities=MODALITIES, feature_dim=16, batch_size=16,
                  learning_starts=16, train_freq=16, seed=0)
    from semi_reward.sb3 import VecIntrinsicReward

    model = _ppo(VecIntrinsicReward(venv, reward), use_sde=True, sde_sample_freq=4)
    sync = PolicySyncCallback(sync_every=32)
    model.learn(64, callback=sync)
    assert sync.n_syncs >= 2 and reward.policy is not None
    obs = {k: torch.as_tensor(v) for k, v in _raw_batch(3).items()}
    out = reward.policy(obs, torch.tensor([True, False]))
    assert out.shape == (3, 2) and torch.isfinite(out).all()
    assert model.policy.action_dist.exploration_mat is not None  # the agent's own draws are back in place
