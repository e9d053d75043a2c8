"""Maze chase: a MsPacman/Alien-like game on a procedurally generated maze.

The player eats pellets in a 15 x 15 cell maze while 2-4 chasers hunt it. Power pellets make the
chasers edible for a while, a fruit appears twice per maze, touching a chaser costs a life, and an
eaten maze is replaced by a new one. Every event has its own sound, drawn
once for the game (per seed with ``sound_design="per_seed"``, anew at each reset with ``"per_level"``).

Example:
    >>> import gymnasium as gym
    >>> import semi_envs
    >>> env = gym.make("SEMI/MazeChase-AV-v0")
    >>> obs, info = env.reset(seed=0)
    >>> env.unwrapped.game.actions
    ('NOOP', 'UP', 'RIGHT', 'DOWN', 'LEFT')
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from semi_envs.arcade.audio import SoundRange
from semi_envs.arcade.engine import ArcadeEnv, ArcadeGame, ArcadeVectorEnv
from semi_envs.arcade.kernels import blit, copy, emit, fill, rand, sprite_offsets

__all__ = ["MazeChaseEnv", "MazeChaseGame", "MazeChaseVectorEnv"]

N = 15  # maze cells per side (odd: walls on even, corridors on odd coordinates before braiding)
CELL = 4  # pixels per cell
ORIGIN = 2  # pixel offset of the maze (rows 0-1 show the lives)
MAX_CHASERS = 4
FRUIT_STEPS = 60
DY = np.array([-1, 0, 1, 0])  # up, right, down, left
DX = np.array([0, 1, 0, -1])
OFF = DY * N + DX  # the same moves on flat cell indices r * N + c
_R, _C = np.divmod(np.arange(N * N), N)
MANHATTAN = (np.abs(_R[:, None] - _R[None]) + np.abs(_C[:, None] - _C[None])).astype(np.int64)
# The cell 4 steps ahead in each direction, clamped to the maze: the ambushers' target.
AHEAD = (np.clip(_R[:, None] + 4 * DY, 0, N - 1) * N + np.clip(_C[:, None] + 4 * DX, 0, N - 1)).astype(np.intp)
REVERSE = np.arange(4)[None, :] == ((np.arange(4) + 2) % 4)[:, None]  # REVERSE[d] marks d's opposite
_CELLS = np.arange(N * N)
_NEIGHBOURS = np.clip(_CELLS[:, None] + OFF, 0, N * N - 1)  # (cells, 4) neighbour in each direction
CELL_PIX = ((ORIGIN + _R * CELL) * 64 + ORIGIN + _C * CELL).astype(np.intp)  # a cell's top-left pixel
PELLET_PIX = CELL_PIX + 65  # the 2 x 2 pellet spot inside a cell
CORNERS = np.array([1 * N + 1, 1 * N + N - 2, (N - 2) * N + 1, (N - 2) * N + N - 2])
PLAYER = sprite_offsets(".##.", "####", "####", ".##.")
CHASER = sprite_offsets(".##.", "####", "####", "#.##")
FRUIT = sprite_offsets(".#..", "####", "####", ".##.")
# Palette roles.
FLOOR, WALL, PELLET, PLAYER_C, FRIGHT, FRUIT_C, CHASER0 = 0, 1, 2, 3, 4, 5, 6
EVENTS = ("pellet", "power", "fruit_spawn", "fruit", "eat_chaser", "death", "clear")
PELLET_E, POWER_E, FRUIT_SPAWN_E, FRUIT_E, EAT_CHASER_E, DEATH_E, CLEAR_E = range(len(EVENTS))
PELLET_POINTS = np.array([0, 10, 50], np.int64)  # by pellet kind: none, pellet, power pellet
# The kernel's requests (bits), both drawn from np_random after the step: a fruit's cell, a new maze.
FRUIT_CELL, NEW_MAZE = 1, 2


# ---------------------------------------------------------------------- the rules (compiled)
@njit(cache=True)
def update(actions, e, s):  # noqa: ANN001, ANN201  (numba-typed: see semi_envs.arcade.kernels)
    """Player turn and move, pellets, chasers, collisions, fruit."""
    for i in range(actions.shape[0]):
        if not e.active[i]:  # about to be reset
            continue
        action = actions[i]
        G = s.cpos.shape[1]
        # Player: turn as soon as the asked way is open, then move on if the way ahead is open.
        old_pos = s.pos[i]
        heading = s.turn_table[i, old_pos, s.dir[i], action]
        pos = s.step_table[i, old_pos, heading]
        s.dir[i] = heading
        s.pos[i] = pos

        # Pellets.
        kind = s.pellets[i, pos]
        if kind and _eat(i, kind, pos, e, s):  # the maze is eaten: a new one after the step
            for _ in range(6 * G):  # the step's draws, as in any other step
                rand(e, i)
            continue

        # Chasers: greedy towards their target with probability greed, else a random open way.
        u = np.empty(6 * G)
        for k in range(6 * G):
            u[k] = rand(e, i)  # u[g] greedy?, u[G + g] moves?, u[2 G + 4 g + d] way d's noise
        ahead = AHEAD[pos, heading]
        scared = s.fright[i] > 0
        weight = -2 if scared else 2  # twice the distance, negated while frightened (run away)
        meet = False
        for g in range(G):
            old_c = s.cpos[i, g]
            if s.mode[i, g] == 0:  # chase the player, ambush ahead of it, or hold a corner
                target = pos
            elif s.mode[i, g] == 1:
                target = ahead
            else:
                target = s.corner[i, g]
            greedy = u[g] < s.greed[i, g]
            # Distances differ by whole cells, so weight 2 makes a greedy chaser's choice the nearest way.
            best, cd = 0.0, 0
            for d in range(4):  # argmax: the first of the highest scores
                dist2 = weight * MANHATTAN[s.step_table[i, old_c, d], target] if greedy else 0
                score = u[2 * G + 4 * g + d] - dist2 + s.exit_penalty[i, old_c, s.cdir[i, g], d]
                if d == 0 or score > best:
                    best, cd = score, d
            s.release[i, g] -= 1
            speed = 0.5 * s.cspeed[i, g] if scared else s.cspeed[i, g]
            if u[G + g] < speed and s.release[i, g] <= 0:
                s.cdir[i, g] = cd
                s.cpos[i, g] = s.step_table[i, old_c, cd]
            # Collisions: same cell, or player and chaser swapped cells.
            c = s.cpos[i, g]
            if c == pos or (c == old_pos and old_c == pos):
                meet = True
                s.met[i, g] = True
        if meet:
            _meet(i, scared, e, s)
        if scared:
            s.fright[i] -= 1

        # Fruit.
        if s.fruit_t[i] > 0:
            s.fruit_t[i] -= 1
            eat_fruit(i, e, s)


@njit(cache=True)
def _eat(i, kind, pos, e, s):  # noqa: ANN001, ANN201
    """Eat the pellet (``kind`` 1) or power pellet (2) at cell ``pos``; return whether the maze is eaten."""
    s.pellets[i, pos] = 0
    s.left[i] -= 1
    e.score[i] += PELLET_POINTS[kind]
    if kind == 1:
        emit(e, i, PELLET_E)
    else:
        s.fright[i] = s.fright_len[i]
        emit(e, i, POWER_E)
    y, x = ORIGIN + (pos // N) * CELL + 1, ORIGIN + (pos % N) * CELL + 1  # erase it from the static layer
    fill(s.background[i], y, y + 2, x, x + 2, e.palettes[i, FLOOR])
    if s.left[i] == s.fruit_next[i] and s.fruit_t[i] == 0:  # a fruit, on a cell drawn after the step
        s.fruit_pos[i] = -1
        s.fruit_t[i] = FRUIT_STEPS
        s.fruit_next[i] = int(s.total[i] * 0.3)
        e.request[i] |= FRUIT_CELL
        emit(e, i, FRUIT_SPAWN_E)
    if s.left[i] == 0:
        e.score[i] += 500
        e.request[i] |= NEW_MAZE
        emit(e, i, CLEAR_E)
        return True
    return False


@njit(cache=True)
def eat_fruit(i, e, s):  # noqa: ANN001, ANN201
    """The player on the fruit's cell eats it."""
    if s.fruit_t[i] > 0 and s.fruit_pos[i] == s.pos[i]:
        e.score[i] += s.fruit_value[i]
        s.fruit_t[i] = 0
        emit(e, i, FRUIT_E)


@njit(cache=True)
def _meet(i, scared, e, s):  # noqa: ANN001, ANN201
    """Chasers met (``s.met``): frightened ones are eaten and go home, else the player dies."""
    G = s.cpos.shape[1]
    if scared:
        n = 0
        for g in range(G):
            if s.met[i, g]:
                s.cpos[i, g] = s.cstart[i, g]
                n += 1
        e.score[i] += 200 * n
        emit(e, i, EAT_CHASER_E, n)
    else:
        e.lives[i] -= 1
        emit(e, i, DEATH_E)
        restart(i, s)
        draw_lives(i, e, s)
    s.met[i] = False


@njit(cache=True)
def restart(i, s):  # noqa: ANN001, ANN201
    """Everybody back to their starts; chasers leave theirs one after the other (as from the ghost house)."""
    s.pos[i] = s.start[i]
    s.dir[i] = 0
    s.fright[i] = 0
    for g in range(s.cpos.shape[1]):
        s.cpos[i, g] = s.cstart[i, g]
        s.cdir[i, g] = 0
        s.release[i, g] = s.release_gap[i] * (g + 1)


@njit(cache=True)
def draw_lives(i, e, s):  # noqa: ANN001, ANN201
    """The lives as marks on the static layer's top row."""
    bg, pal = s.background[i], e.palettes[i]
    fill(bg, 0, 1, 0, bg.shape[1], pal[FLOOR])
    for k in range(max(e.lives[i], 0)):
        fill(bg, 0, 1, ORIGIN + 3 * k, ORIGIN + 3 * k + 2, pal[PLAYER_C])


@njit(cache=True)
def draw(canvas, e, s):  # noqa: ANN001, ANN201
    """Static layer, then fruit, chasers and player."""
    for i in range(canvas.shape[0]):
        c, pal = canvas[i], e.palettes[i]
        copy(c, s.background[i])
        if s.fruit_t[i]:
            p = s.fruit_pos[i]
            blit(c, FRUIT, ORIGIN + (p // N) * CELL, ORIGIN + (p % N) * CELL, pal[FRUIT_C])
        for g in range(s.cpos.shape[1]):
            p = s.cpos[i, g]
            role = FRIGHT if s.fright[i] else CHASER0 + g
            blit(c, CHASER, ORIGIN + (p // N) * CELL, ORIGIN + (p % N) * CELL, pal[role])
        p = s.pos[i]
        blit(c, PLAYER, ORIGIN + (p // N) * CELL, ORIGIN + (p % N) * CELL, pal[PLAYER_C])


def _maze(rng: np.random.Generator, symmetric: bool) -> np.ndarray:
    """A braided (few dead ends, several loops) maze: True = wall, border all walls."""
    half = N // 2 + 1 if symmetric else N  # columns 0..7 hold the left half incl. the centre column
    lim = min(half, N - 1)  # corridor columns are 1..lim-1
    u = iter(rng.random(512).tolist())  # every choice of the generator, drawn at once (fast)
    nodes_c = list(range(1, lim, 2))
    nodes_r = list(range(1, N - 1, 2))
    start = (nodes_r[int(next(u) * len(nodes_r))], nodes_c[int(next(u) * len(nodes_c))])
    free = {start}
    stack = [start]
    moves = ((-1, 0), (0, 1), (1, 0), (0, -1))
    while stack:  # randomised depth-first search: a perfect maze on the odd cells
        r, c = stack[-1]
        nbrs = [
            (r + 2 * dy, c + 2 * dx)
            for dy, dx in moves
            if 0 < r + 2 * dy < N - 1 and 0 < c + 2 * dx < lim and (r + 2 * dy, c + 2 * dx) not in free
        ]
        if not nbrs:
            stack.pop()
            continue
        nr, nc = nbrs[int(next(u) * len(nbrs))]
        free.add(((r + nr) // 2, (c + nc) // 2))
        free.add((nr, nc))
        stack.append((nr, nc))
    # Braid: open a wall at most dead ends, then a few extra loops.
    braid = 0.7 + 0.3 * next(u)
    grid = np.zeros((N, N), bool)
    rows, cols = zip(*free, strict=True)
    grid[list(rows), list(cols)] = True
    neighbours = np.zeros((N, N), np.int64)
    neighbours[1:-1, 1:-1] = grid[:-2, 1:-1].astype(np.int64) + grid[2:, 1:-1] + grid[1:-1, :-2] + grid[1:-1, 2:]
    for r, c in np.argwhere(grid & (neighbours == 1)).tolist():
        if next(u) > braid:
            continue
        options = [
            (r + dy, c + dx)
            for dy, dx in moves
            if 0 < r + 2 * dy < N - 1 and 0 < c + 2 * dx < lim and (r + dy, c + dx) not in free
        ]
        if options:
            free.add(options[int(next(u) * len(options))])
    for _ in range(2 + int(next(u) * 5)):
        r, c = 1 + int(next(u) * (N - 2)), 1 + int(next(u) * (lim - 1))
        if (r + c) % 2 == 1:  # a wall between two corridor nodes
            free.add((r, c))
    walls = np.ones((N, N), bool)
    rows, cols = zip(*free, strict=True)
    walls[list(rows), list(cols)] = False
    if symmetric:
        walls[:, half:] = walls[:, : N - half][:, ::-1]
    return walls


class MazeChaseGame(ArcadeGame):
    """Batch-native maze chase (see the module docstring).

    Generation parameters drawn at each reset and at each new maze (per env): palette; maze (DFS
    maze braided with probability 0.7-1.0 per dead end plus 0-6 extra loops, mirror-symmetric with
    probability 0.5); player start; chaser starts; for each of the ``n_chasers`` chasers a behaviour (target: the
    player, 4 cells ahead of the player, or its home corner), a greed 0.5-0.95 (probability of taking
    the step towards its target rather than a random one) and a speed 0.45-0.75 (probability of moving
    in a step); the release gap 10-25 steps (after a start or a death, chaser k waits k gaps before it
    leaves its start); power-pellet duration 25-60 steps; fruit value 100-500; sound design of the seven
    events (pellet: short tone or square 600-2000 Hz; power: rising chirp; fruit: bright tone with
    partials; fruit_spawn: square blip; eat_chaser: falling chirp; death: long falling chirp or noise;
    clear: tone).

    Dynamics: the player moves one cell per step in its current direction; a direction action turns
    it as soon as that way is open (so it can be pressed early, as in Pac-Man). Chasers do not
    reverse except at dead ends. Meeting a chaser (same cell or crossing) loses a life and returns
    everybody to their starts, unless the chaser is frightened: then it is eaten (200 points) and
    goes home. The rules are :func:`update` and :func:`draw`.
    """

    actions = ("NOOP", "UP", "RIGHT", "DOWN", "LEFT")
    events = EVENTS
    sounds = {
        "pellet": SoundRange(kinds=("tone", "square"), freq=(600.0, 2000.0), duration=(0.015, 0.03), gain=(0.25, 0.4), partials=(1, 3)),
        "power": SoundRange(kinds=("chirp",), freq=(300.0, 700.0), sweep=(1.8, 3.0), duration=(0.04, 0.06), gain=(0.4, 0.6)),
        "fruit_spawn": SoundRange(kinds=("square",), freq=(900.0, 1800.0), duration=(0.02, 0.04), gain=(0.3, 0.5)),
        "fruit": SoundRange(kinds=("tone",), freq=(400.0, 1000.0), duration=(0.04, 0.06), gain=(0.4, 0.6), partials=(3, 6)),
        "eat_chaser": SoundRange(kinds=("chirp",), freq=(1000.0, 2500.0), sweep=(0.3, 0.6), duration=(0.03, 0.05), gain=(0.4, 0.6)),
        "death": SoundRange(kinds=("chirp", "noise"), freq=(200.0, 800.0), sweep=(0.2, 0.5), duration=(0.05, 0.064), gain=(0.5, 0.8)),
        "clear": SoundRange(kinds=("tone",), freq=(500.0, 900.0), duration=(0.05, 0.064), gain=(0.4, 0.6), partials=(2, 4)),
    }
    n_colors = CHASER0 + MAX_CHASERS
    start_lives = 3
    option_defaults: dict[str, Any] = {"n_chasers": 4}

    def validate_options(self, opts: dict[str, Any]) -> None:
        """``n_chasers`` must be an int in [1, 4]."""
        m = opts["n_chasers"]
        if not isinstance(m, (int, np.integer)) or isinstance(m, bool) or not 1 <= m <= MAX_CHASERS:
            raise ValueError(f"n_chasers={m!r} must be an int in [1, {MAX_CHASERS}]")

    state = {  # positions are flat cell indices r * 15 + c
        "walls": (N * N, bool),
        # Per-maze move tables: step_table[cell, d] the cell a move in direction d reaches (itself
        # if a wall is in the way); turn_table[cell, heading, action] the player's new heading;
        # exit_penalty[cell, heading, d] 0 where a chaser may take way d (no reversing, except in a
        # dead end), -1e9 elsewhere.
        "step_table": ((N * N, 4), np.int64),
        "turn_table": ((N * N, 4, 5), np.int64),
        "exit_penalty": ((N * N, 4, 4), float),
        "pellets": (N * N, np.int8),  # 0 none, 1 pellet, 2 power pellet
        "left": np.int64,  # pellets left
        "total": np.int64,
        "pos": np.int64,
        "start": np.int64,
        "dir": np.int64,
        "fright": np.int64,  # steps of fright left
        "fright_len": np.int64,
        "release_gap": np.int64,
        "fruit_pos": np.int64,
        "fruit_t": np.int64,  # steps the fruit stays; 0 = none
        "fruit_value": np.int64,
        "fruit_next": np.int64,  # pellets left when the next fruit appears
        "background": ((64, 64, 3), np.uint8),  # static layer: walls, pellets, lives
        # The chasers: one column per chaser.
        "cpos": ("n_chasers", np.int64),
        "cstart": ("n_chasers", np.int64),
        "cdir": ("n_chasers", np.int64),
        "mode": ("n_chasers", np.int64),  # 0 chase, 1 ambush, 2 corner
        "corner": ("n_chasers", np.int64),
        "greed": ("n_chasers", float),
        "cspeed": ("n_chasers", float),
        "release": ("n_chasers", np.int64),  # steps until each chaser leaves its start
        "met": ("n_chasers", bool),  # scratch: the chasers met this step
    }
    update_kernel = update
    draw_kernel = draw

    def allocate(self) -> None:
        """``n_chasers``, the columns of the chasers' arrays."""
        self.n_chasers = int(self.opts["n_chasers"])

    def generate(self, i: int, rng: np.random.Generator) -> None:
        """Draw env ``i``'s level parameters and its first maze."""
        self.fright_len[i] = rng.integers(25, 61)
        self.fruit_value[i] = 100 * rng.integers(1, 6)
        G = self.n_chasers
        self.mode[i] = rng.integers(0, 3, G)
        self.greed[i] = rng.uniform(0.5, 0.95, G)
        self.cspeed[i] = rng.uniform(0.45, 0.75, G)
        self.release_gap[i] = rng.integers(10, 26)
        self._new_maze(i, rng)

    def _new_maze(self, i: int, rng: np.random.Generator) -> None:
        walls = _maze(rng, symmetric=bool(rng.uniform() < 0.5))
        self.walls[i] = flat_walls = walls.reshape(-1)
        nbr = _NEIGHBOURS
        free = ~flat_walls[nbr] & ~flat_walls[:, None]  # (cells, 4): the way d is open
        self.step_table[i] = np.where(free, nbr, _CELLS[:, None])
        a = np.arange(len(self.actions))
        want = np.maximum(a - 1, 0)
        ok = (a > 0)[None, :] & free[:, want]  # (cells, actions)
        self.turn_table[i] = np.where(
            ok[:, None, :], want[None, None, :], np.arange(4)[None, :, None]
        )
        no_back = free[:, None, :] & ~REVERSE[None]
        exits = np.where(no_back.any(-1, keepdims=True), no_back, free[:, None, :])
        self.exit_penalty[i] = np.where(exits, 0.0, -1e9)
        open_cells = np.flatnonzero(~walls)
        start = open_cells[int(rng.integers(len(open_cells)))]
        self.start[i] = start
        far = open_cells[MANHATTAN[start, open_cells] >= 8]
        G = self.n_chasers
        if len(far) < G:
            far = open_cells
        pick = rng.random(len(far)).argsort()[:G] if len(far) >= G else rng.integers(len(far), size=G)
        self.cstart[i] = far[pick]
        self.corner[i] = CORNERS[rng.random(4).argsort()[:G]]
        pellets = (~walls).reshape(-1).astype(np.int8)
        pellets[start] = 0
        for corner in CORNERS:
            near = open_cells[MANHATTAN[corner, open_cells].argmin()]
            if near != start:
                pellets[near] = 2
        self.pellets[i] = pellets
        self.left[i] = self.total[i] = int((pellets > 0).sum())
        self.fruit_next[i] = int(self.total[i] * 0.7)
        self.fruit_t[i] = 0
        restart(i, self.s)
        # Static layer: walls, pellets, lives.
        pal = self.palettes[i]
        bg = self.background[i]
        bg[:] = pal[FLOOR]
        cells = walls.repeat(CELL, 0).repeat(CELL, 1)
        bg[ORIGIN : ORIGIN + N * CELL, ORIGIN : ORIGIN + N * CELL][cells] = pal[WALL]
        flat = bg.reshape(-1, 3)
        flat[PELLET_PIX[pellets == 1] + 65] = pal[PELLET]
        flat[(PELLET_PIX[pellets == 2][:, None] + _SPOT).ravel()] = pal[PELLET]
        draw_lives(i, self.e, self.s)

    def on_request(self, i: int, code: int, rng: np.random.Generator) -> None:
        """A fruit's cell (the player may be on it: then it is eaten), or a new maze."""
        if code & NEW_MAZE:
            self._new_maze(i, rng)
            self.release[i] -= 1  # the clearing step counts for the chasers' release, as every step
        elif code & FRUIT_CELL:
            open_cells = np.flatnonzero(~self.walls[i])
            self.fruit_pos[i] = open_cells[int(rng.integers(len(open_cells)))]
            eat_fruit(i, self.e, self.s)


_SPOT = np.array([0, 1, 64, 65])  # a 2 x 2 block's pixel offsets on the 64-wide canvas
_DOC_TABLES = """
    ## Observation Space

    | Key | Shape | Dtype | Description |
    |-----|-------|-------|-------------|
    | `image` | `(image_size, image_size, 3)` (default `(64, 64, 3)`) | uint8 | 15 x 15 cell maze (4 px cells), lives as dots on row 0 |
    | `audio` | `(1024,)`, or `(K, 1024)` with `audio_history=K` | float32 in [-1, 1] | 64 ms at 16 kHz: the sounds of this step's events, silence if none |

    ## Action Space

    `Discrete(5)`:

    | Action | Meaning |
    |--------|---------|
    | 0 | NOOP (keep going) |
    | 1 | UP |
    | 2 | RIGHT |
    | 3 | DOWN |
    | 4 | LEFT |

    ## Rewards

    | Event (`info["events"]`) | Reward | Sound |
    |-------|--------|-------|
    | `pellet` | 10 | short tone |
    | `power` (power pellet) | 50 | rising chirp |
    | `fruit_spawn` | 0 | square blip |
    | `fruit` (eaten) | 100-500 (drawn per reset) | bright tone |
    | `eat_chaser` (frightened chaser) | 200 each | falling chirp |
    | `death` (caught) | 0, loses a life | long falling chirp or noise |
    | `clear` (maze eaten, a new maze follows) | 500 | tone |

    The reward is the change of `info["score"]`. An episode ends when the 3 lives are lost
    (`terminated`) or after 4,000 steps (`truncated`, the registered time limit).
"""


class MazeChaseEnv(ArcadeEnv):
    """``SEMI/MazeChase-AV-v0``: MsPacman/Alien-like maze chase with per-event procedural sounds."""

    __doc__ = (__doc__ or "") + _DOC_TABLES
    game_class = MazeChaseGame


class MazeChaseVectorEnv(ArcadeVectorEnv):
    """Batched ``SEMI/MazeChase-AV-v0`` (``gymnasium.make_vec``'s vector entry point)."""

    __doc__ = (__doc__ or "") + _DOC_TABLES
    game_class = MazeChaseGame
