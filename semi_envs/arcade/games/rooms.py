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

from semi_envs.arcade.audio import SoundRange
from semi_envs.arcade.engine import ArcadeEnv, ArcadeGame, ArcadeVectorEnv
from semi_envs.arcade.games._stamp import Stamp
from semi_envs.arcade.raster import sprite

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
PLAYER = Stamp(sprite(".##.", "####", ".##.", "#..#"))
KEY = Stamp(sprite("##..", "#.##", "##.#", "...."))
TREASURE = Stamp(sprite("####", "#..#", "####", "####"))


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
    grid that never cuts a room apart).

    The single env runs scalar twins (:meth:`update_one`, :meth:`draw_one`: the same rules on
    Python scalars, checked step by step against ``update``/``draw`` by ``tests/test_arcade_twins.py``);
    the vector env runs the batched ``update``/``draw``.
    """

    actions = ("NOOP", "UP", "RIGHT", "LEFT", "DOWN")
    events = (*(f"room{k}" for k in range(MAX_ROOMS)), "key", "door", "locked", "treasure")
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

    def allocate(self) -> None:
        """State arrays: tiles of every room, keys, treasure, player, and each room's picture."""
        self.tiles = self.zeros(MAX_ROOMS, T, T, dtype=np.uint8)
        self.cols = self.zeros(dtype=np.int64)  # grid columns (room index = row * cols + col)
        self.n_rooms = self.zeros(dtype=np.int64)
        self.room = self.zeros(dtype=np.int64)
        self.pos = self.zeros(2, dtype=np.int64)  # (row, col) tile of the player
        self.key_state = self.zeros(MAX_KEYS, dtype=np.int64)
        self.key_room = self.zeros(MAX_KEYS, dtype=np.int64)
        self.key_pos = self.zeros(MAX_KEYS, 2, dtype=np.int64)
        self.goal_room = self.zeros(dtype=np.int64)
        self.goal_pos = self.zeros(2, dtype=np.int64)
        self.found = self.zeros(dtype=bool)
        self.visited = self.zeros(MAX_ROOMS, dtype=bool)
        self.floor_rgb = self.zeros(MAX_ROOMS, 3, dtype=np.uint8)
        self.pictures = self.zeros(MAX_ROOMS, *self.canvas_shape, 3, dtype=np.uint8)
        # Move tables (flat position f = room * 256 + row * 16 + col): where each action leads, and
        # which locked door (k + 1, or 0) it bumps into. Rebuilt at reset and when a door opens.
        self.moves = self.zeros(MAX_ROOMS * T * T, len(self.actions), dtype=np.int64)
        self.bumps = self.zeros(MAX_ROOMS * T * T, len(self.actions), dtype=np.int64)
        self.key_flat = self.zeros(MAX_KEYS, dtype=np.int64)
        self.goal_flat = self.zeros(dtype=np.int64)
        self._envs = np.arange(self.num_envs)
        self._hud_y = np.zeros((self.num_envs, MAX_KEYS), np.int64)
        self._hud_x = np.broadcast_to(4 * np.arange(MAX_KEYS), (self.num_envs, MAX_KEYS)).copy()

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

    # ------------------------------------------------------------------ dynamics
    def update(self, actions: np.ndarray) -> None:
        """Walk one tile; go through doorways; pick up keys; unlock doors; find the treasure."""
        envs = self._envs
        here = self.room * (T * T) + self.pos[:, 0] * T + self.pos[:, 1]
        dest = self.moves[envs, here, actions]
        bump = self.bumps[envs, here, actions]
        if np.count_nonzero(bump):
            door = bump > 0
            k = np.maximum(bump - 1, 0)
            has_key = door & (self.key_state[envs, k] == HELD)
            self.emit("locked", door & ~has_key)
            if np.count_nonzero(has_key):
                self.emit("door", has_key)
                for i in np.nonzero(has_key)[0]:  # rare: open both sides of the door, walk in
                    self._unlock(i, int(k[i]))
                    dest[i] = self.moves[i, here[i], actions[i]]
        room = dest >> 8
        entered = room != self.room
        self.room = room
        self.pos = _ROW_COL[dest]  # ((dest >> 4) & 15, dest & 15), a new array
        if np.count_nonzero(entered):
            for r in range(MAX_ROOMS):
                self.emit(f"room{r}", entered & (room == r))
            self.visited[envs, room] |= entered

        # Keys lying under the player.
        found = (self.key_flat == dest[:, None]) & (self.key_state == LYING)
        if np.count_nonzero(found):
            self.key_state[found] = HELD
            self.emit("key", found.any(axis=1))

        at_goal = dest == self.goal_flat
        if np.count_nonzero(at_goal):
            self.found |= at_goal
            self.score += at_goal * TREASURE_POINTS
            self.terminated |= at_goal
            self.emit("treasure", at_goal)

    def _unlock(self, i: int, k: int) -> None:
        """Open env ``i``'s door ``k`` (both sides; its key is used up): repaint, rebuild the moves."""
        self.tiles[i][self.tiles[i] == DOOR0 + k] = FLOOR
        self.key_state[i, k] = USED
        for r in range(int(self.n_rooms[i])):
            self._paint_room(i, r)
        self._build_moves(i)

    def draw(self, canvas: np.ndarray) -> None:
        """The current room's picture, then keys, treasure, player, and held keys in the top wall."""
        canvas[:] = self.pictures[self._envs, self.room]
        state = self.key_state
        lying = (state == LYING) & (self.key_room == self.room[:, None])
        if np.count_nonzero(lying):
            KEY(
                canvas,
                self.key_pos[:, :, 0] * PX,
                self.key_pos[:, :, 1] * PX,
                self.key_rgb,
                alive=lying,
                inside=True,
            )
        held = state == HELD
        if np.count_nonzero(held):
            KEY(canvas, self._hud_y, self._hud_x, self.key_rgb, alive=held, inside=True)
        in_goal_room = self.room == self.goal_room
        if np.count_nonzero(in_goal_room):
            TREASURE(
                canvas,
                self.goal_pos[:, :1] * PX,
                self.goal_pos[:, 1:] * PX,
                self.color(TREASURE_C),
                alive=in_goal_room[:, None],
                inside=True,
            )
        at = self.pos * PX
        PLAYER(canvas, at[:, :1], at[:, 1:], self.color(PLAYER_C), inside=True)


    # ------------------------------------------------------------------ scalar twins (single env)
    # The same rules as update() and draw() above, in the same order and with the same names, on
    # Python ints read from (and written back to) element 0 of the same state arrays.
    def update_one(self, action: int) -> None:
        """Scalar twin of :meth:`update` for the single game (``B = 1``)."""
        row, col = self.pos[0].tolist()
        here = self.room.item() * (T * T) + row * T + col
        dest = self.moves.item(0, here, action)
        bump = self.bumps.item(0, here, action)
        if bump:  # a locked door (bump = k + 1)
            k = bump - 1
            if self.key_state.item(0, k) == HELD:
                self.emit_one("door")
                self._unlock(0, k)  # rare
                dest = self.moves.item(0, here, action)
            else:
                self.emit_one("locked")
        room = dest >> 8
        entered = room != self.room.item()
        self.room[0] = room
        self.pos[0] = ((dest >> 4) & 15, dest & 15)
        if entered:
            self.emit_one(f"room{room}")
            self.visited[0, room] = True

        # Keys lying under the player.
        key_flat, key_state = self.key_flat[0].tolist(), self.key_state[0].tolist()
        found = [key_flat[k] == dest and key_state[k] == LYING for k in range(MAX_KEYS)]
        if True in found:
            for k in range(MAX_KEYS):
                if found[k]:
                    self.key_state[0, k] = HELD
            self.emit_one("key")

        if dest == self.goal_flat.item():  # at the goal
            self.found[0] = True
            self.score[0] += TREASURE_POINTS
            self.terminated[0] = True
            self.emit_one("treasure")

    def draw_one(self, canvas: np.ndarray) -> None:
        """Scalar twin of :meth:`draw`: the same stamps, each one masked copy into a 4 x 4 slice."""
        room = self.room.item()
        canvas[:] = self.pictures[0, room]
        pal = self.palettes[0]
        state = self.key_state[0].tolist()
        if LYING in state:
            key_room = self.key_room[0].tolist()
            for k in range(MAX_KEYS):
                if state[k] == LYING and key_room[k] == room:
                    y, x = self.key_pos[0, k].tolist()
                    _stamp_one(canvas, _KEY_WHERE, y * PX, x * PX, pal[KEY0_C + k])
        if HELD in state:
            for k in range(MAX_KEYS):
                if state[k] == HELD:
                    _stamp_one(canvas, _KEY_WHERE, 0, 4 * k, pal[KEY0_C + k])  # _hud_y, _hud_x
        if room == self.goal_room.item():
            y, x = self.goal_pos[0].tolist()
            _stamp_one(canvas, _TREASURE_WHERE, y * PX, x * PX, pal[TREASURE_C])
        y, x = self.pos[0].tolist()
        _stamp_one(canvas, _PLAYER_WHERE, y * PX, x * PX, pal[PLAYER_C])


def _stamp_one(canvas: np.ndarray, where: np.ndarray, y: int, x: int, rgb: np.ndarray) -> None:
    """A 4 x 4 :class:`Stamp` (``inside=True``) into the single game's canvas at pixel ``(y, x)``.

    The same pixels as the stamp's ``put``: ``where`` is the sprite mask broadcast over RGB.
    """
    np.copyto(canvas[0, y : y + PX, x : x + PX], rgb, where=where)


def _where(spr: Stamp) -> np.ndarray:
    """A 4 x 4 stamp's mask as ``(4, 4, 3)`` bool (``np.copyto``'s ``where`` for one sprite)."""
    mask = np.zeros((PX, PX), bool)
    mask[spr.dy, spr.dx] = True
    return np.ascontiguousarray(np.broadcast_to(mask[:, :, None], (PX, PX, 3)))


_PLAYER_WHERE, _KEY_WHERE, _TREASURE_WHERE = _where(PLAYER), _where(KEY), _where(TREASURE)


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


_FLAT = np.arange(MAX_ROOMS * T * T, dtype=np.int64)
_ROW_COL = np.stack([(_FLAT >> 4) & 15, _FLAT & 15], axis=1)  # flat position -> (row, col) tile
_ROW_COL.flags.writeable = False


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
