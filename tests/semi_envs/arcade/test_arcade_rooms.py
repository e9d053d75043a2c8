"""SEMI/Rooms-AV-v0: every level is solvable, rewards are sparse, sounds mark rooms, keys and doors."""

from __future__ import annotations

from collections import deque

import gymnasium as gym
import numpy as np
import pytest
from _arcade_games_helpers import (
    assert_vector_matches_singles,
    single_and_batched,
    sounding,
    step_pair,
)

import semi_envs  # noqa: F401  (registers the ids)
from semi_envs.arcade.games import rooms as R

ENV_ID = "SEMI/Rooms-AV-v0"
MOVES = {R.UP: (-1, 0), R.RIGHT: (0, 1), R.LEFT: (0, -1), R.DOWN: (1, 0)}


def _plan(game, goals: set[tuple[int, int, int]]) -> list[int] | None:
    """Breadth-first search over (room, row, col) for the shortest walk to any goal tile."""
    cols = int(game.cols[0])
    held = {k for k in range(R.MAX_KEYS) if game.key_state[0, k] == R.HELD}
    start = (int(game.room[0]), int(game.pos[0, 0]), int(game.pos[0, 1]))
    parent: dict[tuple[int, int, int], tuple[tuple[int, int, int], int] | None] = {start: None}
    queue = deque([start])
    while queue:
        node = queue.popleft()
        if node in goals:
            actions = []
            while parent[node] is not None:
                node, a = parent[node]
                actions.append(a)
            return actions[::-1]
        room, y, x = node
        for a, (dy, dx) in MOVES.items():
            ny, nx = y + dy, x + dx
            if not (0 <= ny < R.T and 0 <= nx < R.T):
                nxt = (room + (ny // R.T) * cols + (nx // R.T), ny % R.T, nx % R.T)
            else:
                tile = int(game.tiles[0, room, ny, nx])
                if tile == R.WALL or (tile >= R.DOOR0 and tile - R.DOOR0 not in held):
                    continue
                nxt = (room, ny, nx)
            if nxt not in parent:
                parent[nxt] = (node, a)
                queue.append(nxt)
    return None


def _solve(env, check_step) -> int:
    """Walk to every reachable key, then the treasure; ``check_step`` sees every transition."""
    game = env.unwrapped.game
    for _ in range(8):
        keys = {
            (int(game.key_room[0, k]), int(game.key_pos[0, k, 0]), int(game.key_pos[0, k, 1]))
            for k in range(R.MAX_KEYS)
            if game.key_state[0, k] == R.LYING
        }
        goal = {(int(game.goal_room[0]), int(game.goal_pos[0, 0]), int(game.goal_pos[0, 1]))}
        path = _plan(game, goal) or _plan(game, keys)
        assert path, "neither the treasure nor a key is reachable: unsolvable level"
        for a in path:
            done = check_step(a)
            if done:
                return 1
    raise AssertionError("did not reach the treasure")


@pytest.mark.parametrize("seed", range(8))
def test_levels_are_solvable_and_sounds_mark_the_events(seed):
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=seed)
    game = env.unwrapped.game
    stats = {"rooms": 0, "keys": 0, "doors": 0, "reward": 0.0}

    def check_step(a: int) -> bool:
        room, held = int(game.room[0]), int((game.key_state[0] == R.HELD).sum())
        doors = int((game.tiles[0] >= R.DOOR0).sum())
        obs, reward, term, trunc, info = env.step(a)
        ev = info["events"]
        entered = [e for e in ev if e.startswith("room")]
        assert (len(entered) == 1) == (int(game.room[0]) != room)
        if entered:
            assert entered == [f"room{int(game.room[0])}"]
            stats["rooms"] += 1
        assert ("key" in ev) == (int((game.key_state[0] == R.HELD).sum()) > held)
        assert ("door" in ev) == (int((game.tiles[0] >= R.DOOR0).sum()) < doors)
        assert ("treasure" in ev) == (reward > 0) == term
        assert "locked" not in ev  # the planner never walks into a door it cannot open
        assert bool(np.abs(obs["audio"]).max() > 0) == bool(sounding(game, ev))
        stats["keys"] += "key" in ev
        stats["doors"] += "door" in ev
        stats["reward"] += reward
        assert not trunc
        return term

    n_locks = int((game.key_state[0] == R.LYING).sum())
    assert _solve(env, check_step) == 1
    assert stats["reward"] == R.TREASURE_POINTS  # the only reward of the episode
    assert stats["rooms"] >= 1 and stats["doors"] == n_locks and stats["keys"] == n_locks


def test_locked_door_buzzes_and_blocks_without_its_key():
    env = gym.make(ENV_ID, max_keys=3)
    for seed in range(20):
        env.reset(seed=seed)
        game = env.unwrapped.game
        rooms, ys, xs = np.nonzero(game.tiles[0] >= R.DOOR0)
        if len(rooms):
            break
    room, y, x = int(rooms[0]), int(ys[0]), int(xs[0])
    # stand just inside the room, facing the door
    if y == 0:
        inside, action = (1, x), R.UP
    elif y == R.T - 1:
        inside, action = (R.T - 2, x), R.DOWN
    elif x == 0:
        inside, action = (y, 1), R.LEFT
    else:
        inside, action = (y, R.T - 2), R.RIGHT
    game.room[0] = room
    game.pos[0] = inside
    obs, reward, term, trunc, info = env.step(action)
    assert info["events"] == {"locked"} and np.abs(obs["audio"]).max() > 0
    assert tuple(game.pos[0]) == inside and reward == 0


def test_room_tunes_differ_and_random_walks_rarely_find_the_treasure():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    game = env.unwrapped.game
    tunes = game.bank[0, [game.event_index[f"room{k}"] for k in range(R.MAX_ROOMS)]]
    assert all(not np.array_equal(tunes[a], tunes[b]) for a in range(9) for b in range(a))
    rng = np.random.default_rng(0)
    found = 0
    for seed in range(3):
        env.reset(seed=seed)
        for _ in range(400):
            *_, term, trunc, _info = env.step(int(rng.integers(5)))
            if term:
                found += 1
                break
    assert found <= 1  # sparse: undirected wandering seldom gets any reward


def test_options_errors_and_vector_equivalence():
    with pytest.raises(ValueError, match="max_side"):
        gym.make(ENV_ID, max_side=5)
    with pytest.raises(ValueError, match="max_keys"):
        gym.make(ENV_ID, max_keys=-1)
    small = gym.make(ENV_ID, max_side=2, max_keys=0)
    small.reset(seed=0)
    assert (
        small.unwrapped.game.n_rooms[0] == 4
        and not (small.unwrapped.game.tiles[0] >= R.DOOR0).any()
    )
    assert_vector_matches_singles(ENV_ID, n_envs=3, steps=150)


@pytest.mark.parametrize("seed", range(3))
def test_single_game_matches_a_batched_game_through_keys_doors_and_treasure(seed):
    """The single game and env 0 of a batched game change everything alike along a solving walk.

    Random play seldom reaches a key, a door or the treasure (``tests/semi_envs/arcade/test_arcade_single_vs_batched.py``
    plays at random), so this walks the planner's route while a two-env batch takes the same actions.
    """
    env, vec = single_and_batched(ENV_ID, seed, max_keys=3)
    single, ref = env.game, vec.game
    seen: set[str] = set()

    def check_step(a: int) -> bool:
        _, term, _ = step_pair(single, ref, a, f"seed {seed}")
        seen.update(single.event_names(0))
        return term

    assert _solve(env, check_step) == 1
    assert {"key", "door", "treasure"} <= seen
