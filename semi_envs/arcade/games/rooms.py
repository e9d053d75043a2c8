"""Rooms: sparse-reward exploration of a house of rooms, keys and locked doors, marked by sound.

The screen shows one room at a time (flip-screen, like Adventure or Montezuma's Revenge). Rooms lie
on a 2x2 to 3x3 grid and are joined by doorways along a random spanning tree, so the house is a
maze of rooms with dead ends. Some doorways on the way to the treasure are locked, each by a
coloured door that opens with the key of its colour, lying somewhere the agent can reach before
that door. The only reward is for reaching the treasure, which ends the episode: an agent that
does not explore never sees a reward.

Sounds mark what matters for exploration: **every room has its own tune** (played on entering
it), and picking up a key, unlocking a door, bumping into a locked door without its key and
reaching the treasure each have their own sound, all drawn once for the game (see
``sound_design``). Walking is silent.

Example:
    >>> env = RoomsEnv()  # or gymnasium.make("SEMI/Rooms-AV-v0") after ``import semi_envs``
    >>> obs, info = env.reset(seed=0)
    >>> obs["image"].shape, env.unwrapped.game.actions
    ((64, 64, 3), ('NOOP', 'UP', 'RIGHT', 'LEFT', 'DOWN'))
"""

from __future__ import annotations

import colorsys
from collections import deque
from typing import Any

import numpy as np
from numba import njit

from semi_envs.arcade.audio import SoundRange
from semi_envs.arcade.engine import ArcadeEnv, ArcadeGame, ArcadeVectorEnv
from semi_envs.arcade.kernels import blit, copy, emit, sprite_offsets

__all__ = ["RoomsEnv", "RoomsGame", "RoomsVectorEnv"]

NOOP, UP, RIGHT, LEFT, DOWN = range(5)
T = 16  # tiles per room side (flat positions use 4 bits per coordinate: room * 256 + row * 16 + col)
PX = 4  # pixels per tile
MAX_SIDE = 3
MAX_ROOMS = MAX_SIDE * MAX_SIDE
MAX_KEYS = 3
GAP = (7, 8)  # doorway tiles in the middle of each wall
FLOOR, WALL, DOOR0 = 0, 1, 2  # tile types; DOOR0 + k is the door of key k
ABSENT, LYING, HELD, USED = range(4)  # key states
TREASURE_POINTS = 100
# Palette roles.
WALL_C, PLAYER_C, TREASURE_C, KEY0_C = 1, 2, 3, 4

_DIR = np.array([[0, 0], [-1, 0], [0, 1], [0, -1], [1, 0]], np.int64)
_GRID_R, _GRID_Y, _GRID_X = (
    a.reshape(-1, 1)
    for a in np.meshgrid(np.arange(MAX_ROOMS), np.arange(T), np.arange(T), indexing="ij")
)
PLAYER = sprite_offsets(".##.", "####", ".##.", "#..#")
KEY = sprite_offsets("##..", "#.##", "##.#", "....")
TREASURE = sprite_offsets("####", "#..#", "####", "####")
EVENTS = (*(f"room{k}" for k in range(MAX_ROOMS)), "key", "door", "locked", "treasure")
KEY_E, DOOR_E, LOCKED_E, TREASURE_E = range(MAX_ROOMS, MAX_ROOMS + 4)  # room k's event is k
UNLOCKED = 1  # the kernel's request: a door opened, repaint the rooms and rebuild the move tables


# ---------------------------------------------------------------------- the rules (compiled)
@njit(cache=True)
def update(actions, e, s):  # noqa: ANN001, ANN201  (numba-typed: see semi_envs.arcade.kernels)
    """Walk one tile; go through doorways; pick up keys; unlock doors; find the treasure."""
    for i in range(actions.shape[0]):
        if not e.active[i]:
            continue
        action = actions[i]
        here = s.room[i] * (T * T) + s.pos[i, 0] * T + s.pos[i, 1]
        dest = s.moves[i, here, action]
        bump = s.bumps[i, here, action]
        if bump:  # a locked door (bump = k + 1)
            k = bump - 1
            if s.key_state[i, k] == HELD:  # open both sides, walk in (a door tile is inside the room)
                emit(e, i, DOOR_E)
                tiles = s.tiles[i].reshape(-1)
                for t in range(tiles.size):
                    if tiles[t] == DOOR0 + k:
                        tiles[t] = FLOOR
                s.key_state[i, k] = USED
                dest = here + _DIR[action, 0] * T + _DIR[action, 1]
                e.request[i] = UNLOCKED
            else:
                emit(e, i, LOCKED_E)
        room = dest >> 8
        if room != s.room[i]:
            emit(e, i, room)  # the room's tune
            s.visited[i, room] = True
        s.room[i] = room
        s.pos[i, 0], s.pos[i, 1] = (dest >> 4) & 15, dest & 15

        # Keys lying under the player.
        found = False
        for k in range(MAX_KEYS):
            if s.key_flat[i, k] == dest and s.key_state[i, k] == LYING:
                s.key_state[i, k] = HELD
                found = True
        if found:
            emit(e, i, KEY_E)

        if dest == s.goal_flat[i]:
            s.found[i] = True
            e.score[i] += TREASURE_POINTS
            e.terminated[i] = True
            emit(e, i, TREASURE_E)


@njit(cache=True)
def draw(canvas, e, s):  # noqa: ANN001, ANN201
    """The current room's picture, then keys, treasure, player, and held keys in the top wall."""
    for i in range(canvas.shape[0]):
        c, room, pal = canvas[i], s.room[i], e.palettes[i]
        copy(c, s.pictures[i, room])
        for k in range(MAX_KEYS):
            if s.key_state[i, k] == LYING and s.key_room[i, k] == room:
                blit(c, KEY, s.key_pos[i, k, 0] * PX, s.key_pos[i, k, 1] * PX, pal[KEY0_C + k])
        for k in range(MAX_KEYS):
            if s.key_state[i, k] == HELD:
                blit(c, KEY, 0, 4 * k, pal[KEY0_C + k])
        if room == s.goal_room[i]:
            blit(c, TREASURE, s.goal_pos[i, 0] * PX, s.goal_pos[i, 1] * PX, pal[TREASURE_C])
        blit(c, PLAYER, s.pos[i, 0] * PX, s.pos[i, 1] * PX, pal[PLAYER_C])


class RoomsGame(ArcadeGame):
    """Batch-native multi-room exploration (see the module docstring).

    Generation parameters drawn at each reset (per env): palette (walls, player, treasure, keys)
    and a dark floor colour per room; every sound (one design for the game unless ``sound_design`` says otherwise;
    nine room tunes, tones of 1-5 partials at
    200-1600 Hz, and the key, door, locked and treasure sounds within the ranges of :attr:`sounds`);
    the grid (2 to ``max_side`` rooms a side, rows and columns drawn apart); the doorways (a random
    spanning tree of the grid, so exactly one route between two rooms); the start room and tile;
    the treasure in the room farthest from the start; 0 to ``max_keys`` locked doors on the route
    to the treasure (at most one per doorway of the route), each key in a room reachable with the
    keys before it, preferably behind the previous door; pillars in each room (density 0-0.5 on a
    grid that never cuts a room apart). The rules are :func:`update` and :func:`draw`.
    """

    actions = ("NOOP", "UP", "RIGHT", "LEFT", "DOWN")
    events = EVENTS
    sounds = {
        **{f"room{k}": SoundRange(kinds=("tone",), freq=(200.0, 1600.0), duration=(0.04, 0.064), partials=(1, 5),
                                  gain=(0.25, 0.45)) for k in range(MAX_ROOMS)},
        "key": SoundRange(kinds=("chirp",), freq=(600.0, 1500.0), sweep=(1.5, 2.5), duration=(0.03, 0.06)),
        "door": SoundRange(kinds=("noise", "square"), freq=(150.0, 500.0), sweep=(1.5, 3.0), duration=(0.04, 0.064)),
        "locked": SoundRange(kinds=("square",), freq=(80.0, 160.0), duration=(0.02, 0.04), gain=(0.2, 0.35)),
        "treasure": SoundRange(kinds=("tone", "chirp"), freq=(700.0, 2000.0), sweep=(1.2, 2.0), duration=(0.05, 0.064),
                               partials=(3, 6), gain=(0.5, 0.8)),
    }  # fmt: skip
    n_colors = KEY0_C + MAX_KEYS
    start_lives = 1
    option_defaults: dict[str, Any] = {"max_side": 3, "max_keys": 2}

    def validate_options(self, opts: dict[str, Any]) -> None:
        """``max_side`` must be an int in [2, 3]; ``max_keys`` an int in [0, 3]."""
        side, keys = opts["max_side"], opts["max_keys"]
        if (
            not isinstance(side, (int, np.integer))
            or isinstance(side, bool)
            or not 2 <= side <= MAX_SIDE
        ):
            raise ValueError(
                f"max_side={side!r} must be an int in [2, {MAX_SIDE}] (rooms per side of the grid)"
            )
        if (
            not isinstance(keys, (int, np.integer))
            or isinstance(keys, bool)
            or not 0 <= keys <= MAX_KEYS
        ):
            raise ValueError(
                f"max_keys={keys!r} must be an int in [0, {MAX_KEYS}] (locked doors per house)"
            )

    state = {
        "tiles": ((MAX_ROOMS, T, T), np.uint8),
        "cols": np.int64,  # grid columns (room index = row * cols + col)
        "n_rooms": np.int64,
        "room": np.int64,
        "pos": (2, np.int64),  # (row, col) tile of the player
        "key_state": (MAX_KEYS, np.int64),
        "key_room": (MAX_KEYS, np.int64),
        "key_pos": ((MAX_KEYS, 2), np.int64),
        "goal_room": np.int64,
        "goal_pos": (2, np.int64),
        "found": bool,
        "visited": (MAX_ROOMS, bool),
        "floor_rgb": ((MAX_ROOMS, 3), np.uint8),
        "pictures": ((MAX_ROOMS, 64, 64, 3), np.uint8),  # each room's floor, walls, pillars, doors
        # Move tables (flat position f = room * 256 + row * 16 + col): where each action leads, and
        # which locked door (k + 1, or 0) it bumps into. Rebuilt at reset and when a door opens.
        "moves": ((MAX_ROOMS * T * T, 5), np.int64),
        "bumps": ((MAX_ROOMS * T * T, 5), np.int64),
        "key_flat": (MAX_KEYS, np.int64),
        "goal_flat": np.int64,
    }
    update_kernel = update
    draw_kernel = draw

    # ------------------------------------------------------------------ level generation
    def generate(self, i: int, rng: np.random.Generator) -> None:
        """Draw env ``i``'s house: grid, doorways, locks and keys, pillars, start and treasure."""
        side = self.opts["max_side"]
        rows, cols = int(rng.integers(2, side + 1)), int(rng.integers(2, side + 1))
        n = rows * cols
        self.cols[i], self.n_rooms[i] = cols, n
        edges = _spanning_tree(rows, cols, rng)
        adj: dict[int, list[int]] = {r: [] for r in range(n)}
        for a, b in edges:
            adj[a].append(b)
            adj[b].append(a)
        start = int(rng.integers(n))
        parent, dist = _bfs(adj, start)
        far = max(dist.values())
        goal = int(rng.choice([r for r, d in dist.items() if d == far]))
        route = [goal]
        while route[-1] != start:
            route.append(parent[route[-1]])
        route.reverse()  # start ... goal
        route_edges = list(zip(route[:-1], route[1:], strict=True))
        n_keys = min(
            int(rng.integers(min(1, self.opts["max_keys"]), self.opts["max_keys"] + 1)),
            len(route_edges),
        )
        locked = sorted(rng.choice(len(route_edges), size=n_keys, replace=False).tolist())
        locks = [route_edges[j] for j in locked]  # nearest the start first

        tiles = np.full((MAX_ROOMS, T, T), WALL, np.uint8)
        for r in range(n):
            tiles[r, 1:-1, 1:-1] = FLOOR
            density = rng.uniform(0.0, 0.5)
            py, px = np.meshgrid(np.arange(3, T - 4, 2), np.arange(3, T - 4, 2), indexing="ij")
            pillars = rng.uniform(size=py.shape) < density
            tiles[r, py[pillars], px[pillars]] = WALL
        for a, b in edges:
            kind = (
                DOOR0 + locks.index((a, b)) if (a, b) in locks else FLOOR
            )  # route edges keep their order
            if (b, a) in locks:
                kind = DOOR0 + locks.index((b, a))
            _open_doorway(tiles, a, b, cols, kind)
        self.tiles[i] = tiles

        self.key_state[i] = ABSENT
        spots: dict[int, list[tuple[int, int]]] = {}

        def free_spot(room: int) -> tuple[int, int]:
            if room not in spots:
                even = [(y, x) for y in range(2, T - 1, 2) for x in range(2, T - 1, 2)]
                order = rng.permutation(len(even))
                spots[room] = [even[j] for j in order]
            return spots[room].pop()

        self.pos[i] = free_spot(start)
        previous: set[int] = set()
        for k in range(len(locks)):
            reach = _reachable(adj, start, blocked=locks[k:])
            deeper = sorted(reach - previous) or sorted(reach)
            room = int(rng.choice(deeper))
            self.key_room[i, k] = room
            self.key_pos[i, k] = free_spot(room)
            self.key_state[i, k] = LYING
            previous = reach
        self.goal_room[i] = goal
        self.goal_pos[i] = free_spot(goal)
        self.room[i] = start
        self.found[i] = False
        self.visited[i] = False
        self.visited[i, start] = True
        for r in range(MAX_ROOMS):
            h = rng.uniform()
            self.floor_rgb[i, r] = np.round(
                np.array(colorsys.hsv_to_rgb(h, rng.uniform(0.3, 0.8), rng.uniform(0.08, 0.22)))
                * 255
            )
        for r in range(n):
            self._paint_room(i, r)
        self.key_flat[i] = (
            self.key_room[i] * T * T + self.key_pos[i, :, 0] * T + self.key_pos[i, :, 1]
        )
        self.goal_flat[i] = goal * T * T + self.goal_pos[i, 0] * T + self.goal_pos[i, 1]
        self._build_moves(i)

    def _build_moves(self, i: int) -> None:
        """Env ``i``'s move tables from its tiles (walls and locked doors block; doorways lead on)."""
        cols = int(self.cols[i])
        r, y, x = _GRID_R, _GRID_Y, _GRID_X  # (2304, 1) each
        ty, tx = y + _DIR[None, :, 0], x + _DIR[None, :, 1]  # (2304, 5)
        dr = (ty >= T).astype(np.int64) - (ty < 0)
        dc = (tx >= T).astype(np.int64) - (tx < 0)
        room = r + dr * cols + dc
        ty, tx = ty % T, tx % T
        inside = (dr == 0) & (dc == 0)
        ok_room = (room >= 0) & (room < self.n_rooms[i])
        tile = self.tiles[i, np.clip(room, 0, MAX_ROOMS - 1), ty, tx]
        dest = np.clip(room, 0, MAX_ROOMS - 1) * T * T + ty * T + tx
        passable = ok_room & (tile == FLOOR)  # through a doorway: the far side's gap tile
        here = r * T * T + y * T + x
        self.moves[i] = np.where(passable, dest, here)
        self.bumps[i] = np.where(inside & (tile >= DOOR0), tile.astype(np.int64) - DOOR0 + 1, 0)

    @property
    def key_rgb(self) -> np.ndarray:
        """``(B, MAX_KEYS, 3)`` colour of each key (and of its door)."""
        return self.palettes[:, KEY0_C : KEY0_C + MAX_KEYS]

    def _paint_room(self, i: int, r: int) -> None:
        """Picture of env ``i``'s room ``r``: floor, walls, pillars and locked doors (4x4 px tiles)."""
        pal = self.palettes[i]
        lut = np.empty((DOOR0 + MAX_KEYS, 3), np.uint8)
        lut[FLOOR] = self.floor_rgb[i, r]
        lut[WALL] = pal[WALL_C]
        lut[DOOR0:] = pal[KEY0_C : KEY0_C + MAX_KEYS]
        self.pictures[i, r] = lut[self.tiles[i, r]].repeat(PX, axis=0).repeat(PX, axis=1)

    def on_request(self, i: int, code: int, rng: np.random.Generator) -> None:
        """A door opened (the kernel changed the tiles): repaint env ``i``'s rooms, rebuild its moves."""
        for r in range(int(self.n_rooms[i])):
            self._paint_room(i, r)
        self._build_moves(i)


# ---------------------------------------------------------------------- generation helpers
def _spanning_tree(rows: int, cols: int, rng: np.random.Generator) -> list[tuple[int, int]]:
    """Random spanning tree of the rows x cols grid of rooms (randomised depth-first search)."""
    n = rows * cols
    seen = {int(rng.integers(n))}
    stack = [next(iter(seen))]
    edges: list[tuple[int, int]] = []
    while stack:
        r = stack[-1]
        y, x = divmod(r, cols)
        options = [
            (y + dy) * cols + (x + dx)
            for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1))
            if 0 <= y + dy < rows and 0 <= x + dx < cols and (y + dy) * cols + (x + dx) not in seen
        ]
        if not options:
            stack.pop()
            continue
        nxt = int(options[int(rng.integers(len(options)))])
        seen.add(nxt)
        edges.append((r, nxt))
        stack.append(nxt)
    return edges


def _bfs(adj: dict[int, list[int]], start: int) -> tuple[dict[int, int], dict[int, int]]:
    parent, dist = {start: start}, {start: 0}
    queue = deque([start])
    while queue:
        r = queue.popleft()
        for s in adj[r]:
            if s not in dist:
                dist[s], parent[s] = dist[r] + 1, r
                queue.append(s)
    return parent, dist


def _reachable(adj: dict[int, list[int]], start: int, blocked: list[tuple[int, int]]) -> set[int]:
    cut = set(blocked) | {(b, a) for a, b in blocked}
    seen, queue = {start}, deque([start])
    while queue:
        r = queue.popleft()
        for s in adj[r]:
            if s not in seen and (r, s) not in cut:
                seen.add(s)
                queue.append(s)
    return seen


def _open_doorway(tiles: np.ndarray, a: int, b: int, cols: int, kind: int) -> None:
    """Open (``FLOOR``) or lock (``DOOR0 + k``) the doorway between adjacent rooms ``a`` and ``b``."""
    a, b = min(a, b), max(a, b)
    g = list(GAP)
    if b == a + 1 and a // cols == b // cols:  # b is right of a
        tiles[a, g, T - 1] = kind
        tiles[b, g, 0] = kind
    else:  # b is below a
        tiles[a, T - 1, g] = kind
        tiles[b, 0, g] = kind




_DOC_TABLES = """
    ## Observation Space

    | Key | Shape | Dtype | Description |
    |-----|-------|-------|-------------|
    | `image` | `(image_size, image_size, 3)` (default `(64, 64, 3)`) | uint8 | the current room (16 x 16 tiles of 4 x 4 px), nearest-neighbour resized; held keys in the top wall |
    | `audio` | `(1024,)`, or `(K, 1024)` with `audio_history=K` | float32 in [-1, 1] | 64 ms at 16 kHz: the entered room's tune, key, door, locked and treasure sounds of this step; silence otherwise |

    ## Action Space

    `Discrete(5)`:

    | Action | Meaning |
    |--------|---------|
    | 0 | NOOP |
    | 1 | UP (one tile) |
    | 2 | RIGHT |
    | 3 | LEFT |
    | 4 | DOWN |

    Walking into a locked door with its key opens it (both sides); without the key it buzzes.

    ## Rewards

    | Event | Reward |
    |-------|--------|
    | treasure reached | 100 (and the episode ends, `terminated`) |
    | anything else | 0 |

    Sparse on purpose. The episode is truncated after 4,000 steps. `info["events"]` lists this
    step's events among `room0` ... `room8` (entered that room), `key`, `door`, `locked` and
    `treasure`; each has its own sound. `env.unwrapped.game.visited` holds the rooms seen so far.
"""


class RoomsEnv(ArcadeEnv):
    """``SEMI/Rooms-AV-v0``: find the treasure in a house of rooms, keys and locked doors (sparse reward)."""

    __doc__ = (__doc__ or "") + _DOC_TABLES
    game_class = RoomsGame


class RoomsVectorEnv(ArcadeVectorEnv):
    """Batched ``SEMI/Rooms-AV-v0`` (``gymnasium.make_vec``'s vector entry point)."""

    __doc__ = (__doc__ or "") + _DOC_TABLES
    game_class = RoomsGame
