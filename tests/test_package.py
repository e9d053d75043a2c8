from __future__ import annotations

import gymnasium as gym


def test_semi_envs_registers_namespace():
    import semi_envs

    ids = semi_envs.registered_ids()
    assert all(env_id.startswith("SEMI/") for env_id in ids)
    assert set(ids) <= set(gym.registry)
