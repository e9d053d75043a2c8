"""Tests of the Fetch RGB-D environments (semi_envs.fetch)."""

from __future__ import annotations

import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

import semi_envs
from semi_envs.fetch import FETCH_IDS
from semi_envs.fetch.renderer import HIDDEN_GROUP, RGBDRenderer
from semi_envs.fetch.rgbd import FetchRGBDEnv, InteractionRate

PUSH = "SEMI/FetchPush-RGBD-v0"


def _red_pixels(rgb: np.ndarray) -> int:
    r, g, b = (rgb[..., i].astype(int) for i in range(3))
    return int(((r > 120) & (g < 60) & (b < 60)).sum())


def _geom_id(model: mujoco.MjModel, name: str) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)


@pytest.fixture(scope="module")
def push_env():
    env = gym.make(PUSH, include_state=True)
    yield env
    env.close()


@pytest.fixture(scope="module")
def push3_env():
    env = gym.make("SEMI/FetchPush3-RGBD-v0", include_state=True)
    yield env
    env.close()


# ---------------------------------------------------------------- registration, API, spaces
def test_ids_registered_and_make_by_module_prefix():
    assert set(FETCH_IDS) <= set(semi_envs.registered_ids())
    env = gym.make("semi_envs:SEMI/FetchReach-RGBD-v0")
    assert env.spec.max_episode_steps == 50
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.close()


@pytest.mark.parametrize("env_id", list(FETCH_IDS))
def test_check_env_every_id(env_id):
    env = gym.make(env_id, image_size=32)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=1)
    assert set(obs) == {"rgb", "depth"}
    assert env.unwrapped.metadata["modalities"] == {"rgb": "image", "depth": "depth"}
    assert info["interaction"] is False and info["episode_interaction"] is False
    # The red goal marker is drawn into the observation (only _render_callback moves it there).
    assert _red_pixels(obs["rgb"]) > 0, env_id
    env.close()


def test_observation_contents(push_env):
    obs, _ = push_env.reset(seed=0)
    assert obs["rgb"].shape == (64, 64, 3) and obs["rgb"].dtype == np.uint8
    assert obs["depth"].shape == (64, 64, 1) and obs["depth"].dtype == np.float32
    assert set(obs) == {"rgb", "depth", "observation", "achieved_goal", "desired_goal"}
    assert obs["observation"].shape == (25,)
    assert push_env.unwrapped.metadata["modalities"] == {
        "rgb": "image",
        "depth": "depth",
        "observation": "vector",
    }
    d = obs["depth"]
    assert d.min() >= 0.3 and d.max() <= 3.0
    # The table top (under the image centre) is about 1.6 m from semi_table_camera, which frames
    # the gripper box; the floor beyond the table's edge is clipped to the far end of the range.
    assert 1.2 < float(np.median(d)) < 2.2
    assert d.max() > 2.2
    np.testing.assert_array_equal(obs["desired_goal"], push_env.unwrapped.goal)


def test_goal_marker_follows_goal(push_env):
    counts = []
    for seed in range(4):
        obs, _ = push_env.reset(seed=seed)
        counts.append(_red_pixels(obs["rgb"]))
        for _ in range(3):
            obs, *_ = push_env.step(
                np.array([0.0, 0.0, 1.0, 0.0], np.float32)
            )  # lift clear of the view
        assert _red_pixels(obs["rgb"]) > 0
    assert min(counts) > 0


def test_reset_seed_deterministic_including_images(push_env):
    a, _ = push_env.reset(seed=7)
    b, _ = push_env.reset(seed=7)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    c, _ = push_env.reset(seed=8)
    assert not np.array_equal(a["rgb"], c["rgb"])
    assert not np.array_equal(a["desired_goal"], c["desired_goal"])


def test_physics_identical_to_gymnasium_robotics():
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    push_env = gym.make(PUSH, include_state=True, gripper_box=False)  # the box is the one change to the physics
    ref = gym.make("FetchPush-v4")
    rng = np.random.default_rng(0)
    a, _ = push_env.reset(seed=3)
    b, _ = ref.reset(seed=3)
    for _ in range(15):
        act = rng.uniform(-1, 1, 4).astype(np.float32)
        a, ra, *_ = push_env.step(act)
        b, rb, *_ = ref.step(act)
    # Equal up to the constraint solver's warm start (our reset runs one extra mj_forward to
    # place the goal marker): differences are ~1e-9 m after 15 steps.
    for k in ("observation", "achieved_goal", "desired_goal"):
        np.testing.assert_allclose(a[k], b[k], rtol=0, atol=1e-6)
    assert ra == rb
    ref.close()
    push_env.close()


@pytest.mark.parametrize(
    ("task", "stock"),
    [
        ("reach", "FetchReach-v4"),
        ("pick_and_place", "FetchPickAndPlace-v4"),
        ("slide", "FetchSlide-v4"),
    ],
)
def test_state_vector_identical_to_stock(task, stock):
    """The cached-id _get_obs returns the stock numbers, and the dynamics are the stock ones."""
    import gymnasium_robotics

    from semi_envs.fetch.rgbd import TASKS

    gym.register_envs(gymnasium_robotics)
    ours, ref = TASKS[task](), gym.make(stock).unwrapped
    a, _ = ours.reset(seed=2)
    b, _ = ref.reset(seed=2)
    rng = np.random.default_rng(2)
    for _ in range(8):
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])
        act = rng.uniform(-1, 1, 4).astype(np.float32)
        a, *_ = ours.step(act)
        b, *_ = ref.step(act)
    ref.close()


def test_rewards_same_with_and_without_state(push_env):
    """Without include_state the achieved goal is read directly; rewards must not change."""
    lean = FetchRGBDEnv("push", image_size=16, reward_type="dense")
    rng = np.random.default_rng(1)
    push_env.reset(seed=9)
    lean.reset(seed=9)
    for _ in range(10):
        act = rng.uniform(-1, 1, 4).astype(np.float32)
        _, r_full, _, _, i_full = push_env.step(act)
        _, r_lean, _, _, i_lean = lean.step(act)
        full_dense = -np.linalg.norm(
            push_env.unwrapped.sim._get_obs()["achieved_goal"] - push_env.unwrapped.goal
        )
        assert r_lean == pytest.approx(full_dense, abs=1e-12)
        assert i_full["is_success"] == i_lean["is_success"]
    lean.close()


def test_dense_reward_is_negative_distance():
    env = gym.make(PUSH, reward_type="dense", include_state=True, image_size=16)
    env.reset(seed=0)
    obs, r, *_ = env.step(env.action_space.sample())
    assert r == pytest.approx(-np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"]))
    sparse = env.unwrapped.sim.compute_reward(obs["achieved_goal"], obs["achieved_goal"], {})
    assert sparse == pytest.approx(0.0)  # dense at distance 0
    env.close()


def test_compute_reward_vectorised_for_her(push_env):
    ag = np.zeros((5, 3))
    dg = np.zeros((5, 3))
    dg[2:, 0] = 1.0
    np.testing.assert_array_equal(push_env.unwrapped.compute_reward(ag, dg, {}), [0, 0, -1, -1, -1])


def test_depth_units():
    kw = {"image_size": 24}
    metres = gym.make(PUSH, **kw)
    mm = gym.make(PUSH, depth_units="mm", **kw)
    norm = gym.make(PUSH, depth_units="normalized", depth_range=(0.5, 2.0), **kw)
    dm = metres.reset(seed=2)[0]["depth"]
    np.testing.assert_allclose(mm.reset(seed=2)[0]["depth"], dm * 1000, rtol=1e-6)
    dn = norm.reset(seed=2)[0]["depth"]
    assert dn.min() >= 0.0 and dn.max() <= 1.0
    np.testing.assert_allclose(dn, (np.clip(dm, 0.5, 2.0) - 0.5) / 1.5, atol=1e-6)
    assert mm.observation_space["depth"].high.max() == pytest.approx(3000.0)
    for e in (metres, mm, norm):
        e.close()


def test_fast_depth_matches_mujoco_reference_renderer(push_env):
    """Metric depth of the fast one-pass renderer agrees with mujoco.Renderer on the full scene."""
    env = push_env.unwrapped
    env.reset(seed=4)
    model, data = env.sim.model, env.sim.data
    fast = RGBDRenderer(model, 64, 64, camera="external_camera_0")
    _, d_fast = fast.render(data)
    ref = mujoco.Renderer(model, 64, 64)
    ref.enable_depth_rendering()
    ref.update_scene(data, camera="external_camera_0")
    d_ref = ref.render()
    ref.close()
    # Compare where the full scene shows a part that the fast copy also draws.
    seg = RGBDRenderer(model, 64, 64, camera="external_camera_0", fast=False).segmentation(data)
    drawn = np.flatnonzero(fast.model.geom_group != HIDDEN_GROUP)
    fast.close()
    near = np.isin(seg, drawn) & (d_ref < 2.0)
    assert near.mean() > 0.5
    diff = np.abs(np.clip(d_fast, 0, 3) - np.clip(d_ref, 0, 3))
    assert np.mean(diff[near] > 0.01) < 0.03


def test_fast_render_shows_table_object_fingers_goal():
    env = FetchRGBDEnv("push", image_size=84)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    m = env.sim.model
    must = {
        _geom_id(m, n)
        for n in ("object0", "robot0:l_gripper_finger_link", "robot0:r_gripper_finger_link")
    }
    table = int(
        np.flatnonzero(m.geom_bodyid == mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "table0"))[0]
    )
    seen = set(env._obs_renderer.segmentation(env.sim.data).ravel().tolist())
    assert must | {table} <= seen
    # Bodies hidden as "never in view" really never show up in the full scene, over arm poses
    # that span the reachable workspace above the table.
    full = RGBDRenderer(m, 84, 84, camera="external_camera_0", fast=False)
    never = [
        _geom_id(m, n)
        for n in (
            "robot0:head_pan_link",
            "robot0:head_tilt_link",
            "robot0:shoulder_pan_link",
            "robot0:laser_link",
        )
    ]
    for _ in range(30):
        env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        seg = full.segmentation(env.sim.data)
        assert not np.isin(seg, never).any()
    full.close()
    env.close()


def test_render_model_leaves_physics_untouched():
    env = FetchRGBDEnv("push", image_size=16)
    phys, rend = env.sim.model, env._obs_renderer.model
    assert (rend.geom_group == HIDDEN_GROUP).any() and not (phys.geom_group == HIDDEN_GROUP).any()
    assert (rend.mesh_facenum <= phys.mesh_facenum).all() and (
        rend.mesh_facenum < phys.mesh_facenum
    ).any()
    assert RGBDRenderer.stats(rend)["mesh_faces"] < RGBDRenderer.stats(phys)["mesh_faces"] / 5
    env.close()


@settings(max_examples=6, deadline=None)
@given(h=st.integers(1, 96), w=st.integers(1, 96))
def test_renderer_any_size(push_env, h, w):
    r = RGBDRenderer(push_env.unwrapped.sim.model, w, h)
    rgb, depth = r.render(push_env.unwrapped.sim.data)
    r.close()
    assert rgb.shape == (h, w, 3) and depth.shape == (h, w)
    assert np.all(depth > 0)


def test_render_rgb_array_and_none():
    env = gym.make(PUSH, image_size=16, render_mode="rgb_array", render_size=(90, 120))
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (90, 120, 3) and frame.dtype == np.uint8 and frame.std() > 5
    env.close()
    quiet = FetchRGBDEnv("push", image_size=16)
    quiet.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert quiet.render() is None
    quiet.close()


def test_pickle_roundtrip(push_env):
    clone = pickle.loads(pickle.dumps(push_env))
    a, _ = push_env.reset(seed=5)
    b, _ = clone.reset(seed=5)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    clone.close()


# ---------------------------------------------------------------- interaction (contacts)
def _scripted(env, target_fn, steps):
    """Run a P-controller toward target_fn(obs); return per-step interaction flags and infos."""
    obs, _ = env.reset(seed=0)
    infos = []
    for _ in range(steps):
        target = target_fn(obs)
        grip = obs["observation"][:3]
        act = np.zeros(env.action_space.shape, np.float32)
        act[:3] = np.clip((target - grip) * 10.0, -1, 1)
        obs, _, _, _, info = env.step(act)
        infos.append(info)
    return infos


def _ground_truth_touches(env_id, seed, actions, fingers, objects):
    """Independent check on the stock gymnasium-robotics env: scan data.contact every substep."""
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    raw = gym.make(env_id).unwrapped
    raw.reset(seed=seed)
    m, d = raw.model, raw.data
    finger_ids = {_geom_id(m, n) for n in fingers}
    object_ids = {_geom_id(m, n) for n in objects}
    flags = []
    for a in actions:
        raw._set_action(np.clip(a, -1, 1).astype(np.float64))
        hit = False
        for k in range(raw.n_substeps + 1):
            if k < raw.n_substeps:
                mujoco.mj_step(m, d)
            else:
                raw._step_callback()
                mujoco.mj_forward(m, d)
            if k == 0:
                continue
            for i in range(d.ncon):
                g1, g2 = int(d.contact.geom1[i]), int(d.contact.geom2[i])
                if (g1 in finger_ids and g2 in object_ids) or (
                    g2 in finger_ids and g1 in object_ids
                ):
                    hit = True
        flags.append(hit)
    raw.close()
    return flags


def test_interaction_exact_on_scripted_touch_and_miss():
    fingers = ("robot0:l_gripper_finger_link", "robot0:r_gripper_finger_link")
    env = FetchRGBDEnv("push", include_state=True, gripper_box=False)  # the ground truth runs stock physics
    for toward in (True, False):
        obs, _ = env.reset(seed=0)
        actions, flags, episode = [], [], []
        for _ in range(25):
            obj, grip = obs["observation"][3:6], obs["observation"][:3]
            direction = (obj - grip) if toward else (grip - obj)
            act = np.zeros(4, np.float32)
            act[:2] = np.clip(direction[:2] * 10.0, -1, 1)
            act[2] = 0.0 if toward else 0.5
            actions.append(act)
            obs, _, _, _, info = env.step(act)
            flags.append(info["interaction"])
            episode.append(info["episode_interaction"])
            assert info["interaction_per_object"].shape == (1,)
        truth = _ground_truth_touches("FetchPush-v4", 0, actions, fingers, ("object0",))
        assert flags == truth
        assert any(flags) is toward
        assert episode[-1] is toward
        # episode_interaction is the running OR of the per-step flags
        assert episode == list(np.logical_or.accumulate(flags))
    env.close()


# ---------------------------------------------------------------- the view: box, flags, footprint


def _push_into_block(env: FetchRGBDEnv, obs: dict, steps: int) -> list[dict]:
    """Drive the fingers into the block's centre in the table plane, step after step; the infos."""
    infos = []
    for _ in range(steps):
        obj, grip = obs["observation"][3:6], obs["observation"][:3]
        act = np.zeros(4, np.float32)
        act[:2] = np.clip((obj - grip)[:2] * 10.0, -1, 1)
        obs, _, _, _, info = env.step(act)
        infos.append(info)
    return infos


def test_object_moved_after_a_push_and_not_for_an_untouched_block():
    env = FetchRGBDEnv("push", include_state=True)
    obs, info = env.reset(seed=1)
    assert info["object_moved"] is False
    for _ in range(10):  # straight up: nothing touches the block
        obs, _, _, _, info = env.step(np.array([0, 0, 1, 0], np.float32))
        assert info["object_moved"] is False and not info["interaction"]
    obs, info = env.reset(seed=1)
    infos = _push_into_block(env, obs, 40)
    assert any(i["interaction"] for i in infos)
    assert infos[-1]["object_moved"] is True
    first_moved = next(t for t, i in enumerate(infos) if i["object_moved"])
    assert any(i["interaction"] for i in infos[: first_moved + 1])  # it moved because it was pushed
    env.close()


def test_gripper_travel_is_the_grip_sites_distance_from_its_episode_start():
    env = FetchRGBDEnv("push", include_state=True)
    obs, info = env.reset(seed=3)
    start = obs["observation"][:3].copy()
    assert info["gripper_travel"] == 0.0
    for _ in range(6):  # straight up, away from the block
        obs, _, _, _, info = env.step(np.array([0, 0, 1, 0], np.float32))
    assert info["gripper_travel"] == pytest.approx(np.linalg.norm(obs["observation"][:3] - start), abs=1e-6)
    assert info["gripper_travel"] > 0.1
    obs, info = env.reset(seed=4)  # every episode starts the gripper at the same place
    assert info["gripper_travel"] == 0.0 and np.allclose(obs["observation"][:3], start)
    env.close()


def test_gripper_box_keeps_the_gripper_in_view():
    rng = np.random.default_rng(0)
    boxed = FetchRGBDEnv("push", include_state=True)
    loose = FetchRGBDEnv("push", include_state=True, gripper_box=False)
    assert boxed.gripper_box and not loose.gripper_box
    low, high = (np.array(v) for v in semi_envs.fetch.view.GRIPPER_BOXES["push"])
    left = []
    for env in (boxed, loose):
        env.reset(seed=0)
        out = 0
        for t in range(150):  # saturated pushes toward every wall and corner, then random
            act = np.sign(rng.uniform(-1, 1, 4)).astype(np.float32) if t % 50 < 40 else rng.uniform(-1, 1, 4).astype(np.float32)
            for _ in range(3):
                obs, _, _, _, info = env.step(act)
                out += not info["gripper_in_view"]
                if env is boxed:
                    assert np.all(env.sim.data.mocap_pos[0] >= low - 1e-9) and np.all(env.sim.data.mocap_pos[0] <= high + 1e-9)
        left.append(out)
    assert left[0] == 0 and left[1] > 20  # without the box the arm leaves this camera's frame
    boxed.close()
    loose.close()


def test_view_report_footprint_from_projection_and_mask():
    env = FetchRGBDEnv("push")
    pixels, ratios = [], []
    for seed in range(100):
        env.reset(seed=seed)
        r = env.view_report()
        pixels.append(r["object_pixels"])
        # the visible mask never exceeds the projected silhouette (but for the pixels along its edge)
        assert r["object_pixels"] <= 1.15 * r["object_projected_pixels"] + 4
        ratios.append(r["object_pixels"] / max(1.0, r["object_projected_pixels"]))
    assert np.mean(pixels) >= 36  # at least 6 x 6 pixels at 64 x 64
    assert 0.8 < np.median(ratios) < 1.15  # where nothing is in front, mask and projection agree
    env.close()
    old = FetchRGBDEnv("push", camera="external_camera_0")
    old.reset(seed=0)
    assert old.view_report()["object_pixels"] < 0.6 * np.mean(pixels) and not old.gripper_box
    old.close()


def test_interaction_per_object_push3(push3_env):
    env = push3_env.unwrapped
    obs, _ = env.reset(seed=0)
    m, d = env.sim.model, env.sim.data
    target_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "object1")
    per_object = np.zeros(3, bool)
    for _ in range(40):
        grip = obs["observation"][:3]
        obj1 = d.site_xpos[target_site].copy()
        act = np.zeros(4, np.float32)
        act[:2] = np.clip((obj1 - grip)[:2] * 10.0, -1, 1)
        obs, _, _, _, info = env.step(act)
        per_object |= info["interaction_per_object"]
        assert info["interaction"] == bool(info["interaction_per_object"].any())
        if per_object[1]:
            break
    assert per_object[1], "the scripted push never reached object1"
    np.testing.assert_array_equal(info["episode_interaction_per_object"], per_object)
    goal_object = InteractionRate("episode_interaction_per_object", index=0)
    touched_one = InteractionRate("episode_interaction_per_object", index=1)
    for rate in (goal_object, touched_one):
        rate.update(info, False, True)
    assert (goal_object.rate, touched_one.rate) == (float(per_object[0]), 1.0)
    assert obs["observation"].shape == (55,)


def test_push3_reset_places_objects_apart(push3_env):
    env = push3_env.unwrapped
    m, d = env.sim.model, env.sim.data
    for seed in range(5):
        env.reset(seed=seed)
        pos = [
            d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"object{i}")][:2]
            for i in range(3)
        ]
        for i in range(3):
            assert np.linalg.norm(pos[i] - env.sim.initial_gripper_xpos[:2]) >= 0.1
            for j in range(i):
                assert np.linalg.norm(pos[i] - pos[j]) >= 0.08


def test_reach_has_no_objects():
    env = gym.make("SEMI/FetchReach-RGBD-v0", image_size=16)
    env.reset(seed=0)
    _, _, _, _, info = env.step(env.action_space.sample())
    assert info["interaction"] is False and info["interaction_per_object"].shape == (0,)
    env.close()


def test_interaction_rate_tracker_vector_and_single():
    rate = InteractionRate()
    # vector infos: env 0 ends touched, env 1 ends untouched, env 2 still running
    rate.update(
        {"episode_interaction": np.array([True, False, True])},
        np.zeros(3, bool),
        np.array([True, True, False]),
    )
    assert (rate.episodes, rate.touched) == (2, 1)
    rate.update({"episode_interaction": True}, True, False)
    assert rate.rate == pytest.approx(2 / 3)
    assert np.isnan(InteractionRate().rate)


# ---------------------------------------------------------------- gripper rotation
def _gripper_yaw(env) -> float:
    m, d = env.sim.model, env.sim.data
    bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "robot0:gripper_link")
    x_axis = d.xmat[bid].reshape(3, 3)[:, 1]  # the finger axis is horizontal when pointing down
    return float(np.arctan2(x_axis[1], x_axis[0]))


def test_gripper_rotation_rotates_the_gripper():
    env = FetchRGBDEnv("push", image_size=16, gripper_rotation=True, max_rotation=0.1)
    assert env.action_space.shape == (5,)
    env.reset(seed=0)
    yaw0 = _gripper_yaw(env)
    for _ in range(8):
        env.step(np.array([0, 0, 0, 0, 1.0], np.float32))
    assert env.gripper_yaw == pytest.approx(0.8)
    turned = np.angle(np.exp(1j * (_gripper_yaw(env) - yaw0)))
    assert abs(abs(turned) - 0.8) < 0.15
    for _ in range(30):  # the commanded yaw saturates at rotation_limit
        env.step(np.array([0, 0, 0, 0, -1.0], np.float32))
    assert env.gripper_yaw == pytest.approx(-np.pi / 2)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(4, np.float32))
    env.close()


def test_four_d_action_keeps_orientation(push_env):
    env = push_env.unwrapped
    env.reset(seed=0)
    yaw0 = _gripper_yaw(env)
    for _ in range(5):
        env.step(np.array([0.5, 0.0, 0.0, 0.0], np.float32))
    assert abs(np.angle(np.exp(1j * (_gripper_yaw(env) - yaw0)))) < 0.05
    with pytest.raises(ValueError, match="gripper_rotation=True"):
        env.step(np.zeros(5, np.float32))


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"reward_type": "shaped"}, ValueError, "'sparse'"),
        ({"image_size": 0}, ValueError, "image_size"),
        ({"image_size": (64, 0)}, ValueError, "image_size"),
        ({"image_size": 64.0}, ValueError, "int"),
        ({"camera": "nope"}, ValueError, "external_camera_0"),
        ({"depth_units": "cm"}, ValueError, "'mm'"),
        ({"depth_range": (2.0, 1.0)}, ValueError, "near < far"),
        ({"depth_range": 3.0}, ValueError, "pair"),
        ({"interaction_with": "arm"}, ValueError, "fingers"),
        ({"render_mode": "human"}, ValueError, "rgb_array"),
        ({"task": "stack"}, ValueError, "push3"),
        ({"imgae_size": 32}, TypeError, "image_size"),
    ],
)
def test_bad_options_raise_with_fix(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        FetchRGBDEnv(**{"task": "push", **kwargs})


def test_bad_action_values(push_env):
    push_env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        push_env.unwrapped.step(np.array([np.nan, 0, 0, 0], np.float32))


def test_no_gl_backend_error_names_packages(monkeypatch):
    from semi_envs.fetch import gl

    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)  # restored after the test
    monkeypatch.delitem(__import__("sys").modules, "mujoco")
    tried = []
    with pytest.raises(gl.GLBackendError, match="libegl1 libegl-mesa0 libgl1-mesa-dri") as err:
        gl.select_gl_backend(probe=lambda name: tried.append(name) or "no display")
    assert tried == ["egl", "osmesa"]
    assert "libosmesa6" in str(err.value)
    # EGL failing falls back to OSMesa
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    assert gl.select_gl_backend(probe=lambda name: None if name == "osmesa" else "fail") == "osmesa"


def test_invalid_mujoco_gl_value(monkeypatch):
    from semi_envs.fetch import gl

    monkeypatch.setenv("MUJOCO_GL", "vulkan")
    with pytest.raises(gl.GLBackendError, match="egl or osmesa"):
        gl.select_gl_backend()


def test_backend_chosen_automatically_in_fresh_process():
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    code = "import os, semi_envs.fetch.renderer; print(os.environ['MUJOCO_GL'])"
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] in ("egl", "osmesa")


@pytest.mark.slow
def test_async_vector_env_two_processes():
    # This test process has rendered with EGL already, so workers must not be forked; a spawned
    # worker starts a fresh interpreter, hence the "semi_envs:" prefix that imports the package.
    fns = [lambda: gym.make("semi_envs:" + PUSH, image_size=32)] * 2
    envs = gym.vector.AsyncVectorEnv(fns, context="spawn")
    obs, _ = envs.reset(seed=0)
    assert obs["rgb"].shape == (2, 32, 32, 3)
    rate = InteractionRate()
    for _ in range(60):
        obs, _, term, trunc, infos = envs.step(envs.action_space.sample())
        rate.update(infos, term, trunc)
    assert rate.episodes == 2
    envs.close()


@pytest.mark.slow
def test_fork_after_egl_raises_instead_of_hanging(push_env):
    push_env.reset(seed=0)  # this process has an EGL context now
    envs = gym.vector.AsyncVectorEnv([lambda: gym.make(PUSH, image_size=16)], context="fork")
    with pytest.raises(RuntimeError, match="context='spawn'"):
        envs.reset(seed=0)
    envs.close(terminate=True)


def test_push3_state_vector_layout(push3_env):
    """Push3's extra 30 numbers are object1/2 states, computed like the stock Push ones."""
    env = push3_env.unwrapped
    obs, _ = env.reset(seed=3)
    for _ in range(3):
        obs, *_ = env.step(np.array([0.3, -0.2, 0.0, 0.0], np.float32))
    m, d, u = env.sim.model, env.sim.data, env.sim._utils
    v = obs["observation"]
    dt = env.sim.n_substeps * m.opt.timestep
    grip = u.get_site_xpos(m, d, "robot0:grip")
    for i, name in enumerate(("object1", "object2")):
        block = v[25 + 15 * i : 40 + 15 * i]
        pos = u.get_site_xpos(m, d, name)
        np.testing.assert_allclose(block[0:3], pos)
        np.testing.assert_allclose(block[3:6], pos - grip)
        velp = u.get_site_xvelp(m, d, name) * dt - u.get_site_xvelp(m, d, "robot0:grip") * dt
        np.testing.assert_allclose(block[9:12], velp, atol=1e-12)
        np.testing.assert_allclose(block[12:15], u.get_site_xvelr(m, d, name) * dt, atol=1e-12)


def test_touch_inside_a_step_is_counted(push_env):
    """Pushing the block, many steps touch it only in mid-step substeps: a check of the contact
    list at the end of each step would miss them; info["interaction"] must not."""
    env = push_env.unwrapped
    obs, _ = env.reset(seed=0)
    m, d = env.sim.model, env.sim.data
    fingers = {
        _geom_id(m, n) for n in ("robot0:l_gripper_finger_link", "robot0:r_gripper_finger_link")
    }
    block = _geom_id(m, "object0")
    mid_step_only = 0
    for _ in range(15):
        o, g = obs["observation"][3:6], obs["observation"][:3]
        act = np.zeros(4, np.float32)
        act[:2] = np.clip((o - g)[:2] * 20.0, -1, 1)
        obs, _, _, _, info = env.step(act)
        pairs = {(int(d.contact.geom1[i]), int(d.contact.geom2[i])) for i in range(d.ncon)}
        at_end = any(block in p and set(p) & fingers for p in pairs)
        assert info["interaction"] or not at_end  # a touch at the final state is always counted
        mid_step_only += int(info["interaction"] and not at_end)
    assert mid_step_only >= 2


def test_no_adroit_notice_on_a_fetch_command():
    """gymnasium-robotics' notice about its Adroit envs (none of ours) stays off stderr."""
    import subprocess
    import sys

    code = "import gymnasium as gym, semi_envs; gym.make('SEMI/FetchPush-RGBD-v0').reset(seed=0)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "Adroit" not in out.stderr


def test_table_camera_never_sees_the_parts_its_render_copy_hides():
    """Over saturated and random moves into every corner of the gripper box, in the full scene."""
    from semi_envs.fetch.renderer import OUT_OF_VIEW_BODIES

    env = FetchRGBDEnv("push", image_size=64)
    m = env.sim.model
    full = RGBDRenderer(m, 64, 64, camera="semi_table_camera", fast=False)
    hidden = set(OUT_OF_VIEW_BODIES["semi_table_camera"]) - {"robot0:mocap", "robot0:base_link"}  # seen at the edge
    never = [g for g in range(m.ngeom) if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g]) in hidden]
    rng = np.random.default_rng(0)
    for ep in range(3):
        env.reset(seed=ep)
        for t in range(50):
            act = np.sign(rng.uniform(-1, 1, 4)) if t % 20 < 12 else rng.uniform(-1, 1, 4)
            env.step(act.astype(np.float32))
            assert not np.isin(full.segmentation(env.sim.data), never).any()
    full.close()
    env.close()
