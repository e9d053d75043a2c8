"""What ``import semi_envs`` registers: every family's ids, each with an entry point that resolves."""

from __future__ import annotations

import importlib
import importlib.util

import gymnasium as gym


def test_semi_envs_registers_every_family():
    import semi_envs
    from semi_envs import ale, arcade, fetch, vizdoom

    ids = semi_envs.registered_ids()
    assert ids == sorted(i for i in gym.registry if i.startswith("SEMI/"))
    expected = {*fetch.FETCH_IDS, *fetch.FETCH_AUDIO_IDS, *(f"SEMI/{g[0]}-AV-v0" for g in arcade.GAMES),
                *(f"SEMI/{g}-ALE-AV-v0" for g in ale.ALE_GAMES)}
    if vizdoom.available():
        expected |= {vizdoom.env_id(name) for name in vizdoom.SCENARIOS}
    assert set(ids) == expected
    assert len(fetch.FETCH_IDS) == 5 and len(arcade.GAMES) == 6 and len(ale.ALE_GAMES) == 7
    for env_id in ids:  # every entry point names a class that exists (nothing is constructed)
        module, _, name = gym.spec(env_id).entry_point.partition(":")
        if module.startswith(("semi_envs.fetch", "semi_envs.arcade")):  # the others need their extras
            assert isinstance(getattr(importlib.import_module(module), name), type), env_id
        else:
            assert importlib.util.find_spec(module) is not None, env_id
