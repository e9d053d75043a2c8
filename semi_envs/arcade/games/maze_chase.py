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

from semi_envs.arcade.audio import SoundRange
from semi_envs.arcade.engine import ArcadeEnv, ArcadeGame, ArcadeVectorEnv
from semi_envs.arcade.raster import blit_at, put_pixels, sprite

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
_MANHATTAN2 = 2 * MANHATTAN
# The cell 4 steps ahead in each direction, clamped to the maze: the ambushers' target.
AHEAD = (np.clip(_R[:, None] + 4 * DY, 0, N - 1) * N + np.clip(_C[:, None] + 4 * DX, 0, N - 1)).astype(np.intp)
REVERSE = np.arange(4)[None, :] == ((np.arange(4) + 2) % 4)[:, None]  # REVERSE[d] marks d's opposite
_CELLS = np.arange(N * N)
_NEIGHBOURS = np.clip(_CELLS[:, None] + OFF, 0, N * N - 1)  # (cells, 4) neighbour in each direction
CELL_PIX = ((ORIGIN + _R * CELL) * 64 + ORIGIN + _C * CELL).astype(np.intp)  # a cell's top-left pixel
PELLET_PIX = CELL_PIX + 65  # the 2 x 2 pellet spot inside a cell
CORNERS = np.array([1 * N + 1, 1 * N + N - 2, (N - 2) * N + 1, (N - 2) * N + N - 2])
PLAYER = sprite(".##.", "####", "####", ".##.")
CHASER = sprite(".##.", "####", "####", "#.##")
FRUIT = sprite(".#..", "####", "####", ".##.")
# Palette roles.
FLOOR, WALL, PELLET, PLAYER_C, FRIGHT, FRUIT_C, CHASER0 = 0, 1, 2, 3, 4, 5, 6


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
    goes home.

    The single env runs the scalar twins :meth:`update_one` and :meth:`draw_one` (the same rules in
    plain Python over element 0 of the state arrays; measured on a loaded 2-core machine, a whole
    single-env step went from about 150 to 70 us); the vector env runs the batched ``update`` and
    ``draw``.
    """

    actions = ("NOOP", "UP", "RIGHT", "DOWN", "LEFT")
    events = ("pellet", "power", "fruit_spawn", "fruit", "eat_chaser", "death", "clear")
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

    def allocate(self) -> None:
        """State arrays (positions are flat cell indices ``r * 15 + c``) and the background layer."""
        self.n_chasers = G = int(self.opts["n_chasers"])
        self.walls = self.zeros(N * N, dtype=bool)
        # Per-maze move tables: STEP[cell, d] the cell a move in direction d reaches (itself if a
        # wall is in the way); TURN[cell, heading, action] the player's new heading; EXITS[cell,
        # heading] the ways a chaser may take (no reversing, except in a dead end).
        self.step_table = self.zeros(N * N, 4, dtype=np.intp)
        self.turn_table = self.zeros(N * N, 4, len(self.actions), dtype=np.intp)
        self.exits = self.zeros(N * N, 4, 4, dtype=bool)
        self.exit_penalty = self.zeros(N * N, 4, 4)  # 0 where EXITS allows the way, -1e9 elsewhere
        self.target_sel = self.zeros(3, self.n_chasers, dtype=np.intp)  # one-hot of each chaser's mode
        self.pellets = self.zeros(N * N, dtype=np.int8)  # 0 none, 1 pellet, 2 power pellet
        self.left = self.zeros(dtype=np.int64)  # pellets left
        self.total = self.zeros(dtype=np.int64)
        self.pos = self.zeros(dtype=np.intp)
        self.start = self.zeros(dtype=np.intp)
        self.dir = self.zeros(dtype=np.intp)
        self.cpos = self.zeros(G, dtype=np.intp)
        self.cstart = self.zeros(G, dtype=np.intp)
        self.cdir = self.zeros(G, dtype=np.intp)
        self.mode = self.zeros(G, dtype=np.intp)  # 0 chase, 1 ambush, 2 corner
        self.corner = self.zeros(G, dtype=np.intp)
        self.greed = self.zeros(G)
        self.cspeed = self.zeros(G)
        self.release = self.zeros(G, dtype=np.int64)  # steps until each chaser leaves its start
        self.release_gap = self.zeros(dtype=np.int64)
        self.fright = self.zeros(dtype=np.int64)  # steps of fright left
        self.fright_len = self.zeros(dtype=np.int64)
        self.fruit_pos = self.zeros(dtype=np.intp)
        self.fruit_t = self.zeros(dtype=np.int64)  # steps the fruit stays; 0 = none
        self.fruit_value = self.zeros(dtype=np.int64)
        self.fruit_next = self.zeros(dtype=np.int64)  # pellets left when the next fruit appears
        self.background = self.zeros(*self.canvas_shape, 3, dtype=np.uint8)
        self._envs = np.arange(self.num_envs)
        self._e2 = self._envs[:, None]
        self._pix = np.arange(self.num_envs) * (64 * 64)
        # The scalar twins' Python-list copies of env 0's move tables (step_table, exit_penalty),
        # made on demand; every new maze clears them (_new_maze is the only writer of the tables).
        self._tables_one: tuple[list, list] | None = None

    def generate(self, i: int, rng: np.random.Generator) -> None:
        """Draw env ``i``'s level parameters and its first maze."""
        self.fright_len[i] = rng.integers(25, 61)
        self.fruit_value[i] = 100 * rng.integers(1, 6)
        G = self.n_chasers
        self.mode[i] = rng.integers(0, 3, G)
        self.target_sel[i] = self.mode[i][None, :] == np.arange(3)[:, None]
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
        self.exits[i] = np.where(no_back.any(-1, keepdims=True), no_back, free[:, None, :])
        self.exit_penalty[i] = np.where(self.exits[i], 0.0, -1e9)
        self._tables_one = None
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
        self._restart(self._envs == i)
        # Static layer: walls, pellets, lives.
        pal = self.palettes[i]
        bg = self.background[i]
        bg[:] = pal[FLOOR]
        cells = walls.repeat(CELL, 0).repeat(CELL, 1)
        bg[ORIGIN : ORIGIN + N * CELL, ORIGIN : ORIGIN + N * CELL][cells] = pal[WALL]
        flat = bg.reshape(-1, 3)
        flat[PELLET_PIX[pellets == 1] + 65] = pal[PELLET]
        flat[(PELLET_PIX[pellets == 2][:, None] + _SPOT).ravel()] = pal[PELLET]
        self._draw_lives(i)

    def _draw_lives(self, i: int) -> None:
        bg = self.background[i]
        bg[0, :] = self.palettes[i, FLOOR]
        for k in range(int(max(self.lives[i], 0))):
            bg[0, ORIGIN + 3 * k : ORIGIN + 3 * k + 2] = self.palettes[i, PLAYER_C]

    def _restart(self, mask: np.ndarray) -> None:
        """Everybody back to their starts in the envs of ``mask``."""
        self.pos[mask] = self.start[mask]
        self.dir[mask] = 0
        self.cpos[mask] = self.cstart[mask]
        self.cdir[mask] = 0
        self.fright[mask] = 0
        # Chasers leave their starts one after the other (as from the ghost house).
        self.release[mask] = self.release_gap[mask, None] * np.arange(1, self.n_chasers + 1)

    def update(self, actions: np.ndarray) -> None:
        """Player turn and move, pellets, chasers, collisions, fruit, maze clear."""
        envs, e2 = self._envs, self._e2
        # Player: turn as soon as the asked way is open, then move on if the way ahead is open.
        self.dir = heading = self.turn_table[envs, self.pos, self.dir, actions]
        old_pos = self.pos
        self.pos = pos = self.step_table[envs, old_pos, heading]

        # Pellets.
        kind = self.pellets[envs, pos]
        if np.count_nonzero(kind):
            self._eat(kind, pos)

        # Chasers: greedy towards their target with probability greed, else a random open way.
        G = self.n_chasers
        u = self.rand(6 * G)
        u_greedy, u_move, u_dir = u[:, :G], u[:, G : 2 * G], u[:, 2 * G :].reshape(-1, G, 4)
        cand = self.step_table[e2, self.cpos]  # (B, G, 4) neighbour cells
        ahead = AHEAD[pos, heading][:, None]
        sel = self.target_sel  # (B, 3, G): chase the player, ambush ahead of it, or hold a corner
        target = np.where(sel[:, 0], pos[:, None], np.where(sel[:, 1], ahead, self.corner))  # sel is one-hot
        dist2 = _MANHATTAN2[cand, target[..., None]]  # twice the distance
        scared = self.fright > 0
        any_scared = np.count_nonzero(scared)
        if any_scared:
            dist2 = np.where(scared[:, None, None], -dist2, dist2)
        # Distances differ by whole cells, so weight 2 makes a greedy chaser's choice the nearest way.
        score = u_dir - (u_greedy < self.greed)[..., None] * dist2 + self.exit_penalty[e2, self.cpos, self.cdir]
        cd = score.argmax(-1)
        speed = (
            np.where(scared[:, None], 0.5 * self.cspeed, self.cspeed) if any_scared else self.cspeed
        )
        self.release -= 1
        moves = (u_move < speed) & (self.release <= 0)
        old_c = self.cpos
        self.cdir = np.where(moves, cd, self.cdir)
        self.cpos = np.where(moves, self.step_table[e2, old_c, cd], old_c)

        # Collisions: same cell, or player and chaser swapped cells.
        p = pos[:, None]
        meet = (self.cpos == p) | ((self.cpos == old_pos[:, None]) & (old_c == p))
        if np.count_nonzero(meet):
            self._meet(meet, scared)
        if any_scared:
            self.fright -= scared

        # Fruit.
        if np.count_nonzero(self.fruit_t):
            self.fruit_t -= self.fruit_t > 0
            got = (self.fruit_t > 0) & (self.fruit_pos == self.pos)
            if np.count_nonzero(got):
                self.score += np.where(got, self.fruit_value, 0)
                self.fruit_t[got] = 0
                self.emit("fruit", got)

    def _eat(self, kind: np.ndarray, pos: np.ndarray) -> None:
        envs = self._envs
        ate = kind > 0
        power = kind == 2
        self.pellets[envs, pos] = 0
        self.left -= ate
        self.score += _PELLET_POINTS[kind]
        self.emit("pellet", kind == 1)
        if np.count_nonzero(power):
            self.fright = np.where(power, self.fright_len, self.fright)
            self.emit("power", power)
        # Erase the pellet from the static layer.
        idx = np.nonzero(ate)[0]
        # (4, M) pixel indices: put() cycles the M envs' floor colours along each row.
        put_pixels(self.background, _SPOT[:, None] + (self._pix[idx] + PELLET_PIX[pos[idx]]), self.packed[idx, FLOOR])
        spawn = ate & (self.left == self.fruit_next) & (self.fruit_t == 0)
        if np.count_nonzero(spawn):
            self._spawn_fruit(spawn)
        clear = ate & (self.left == 0)
        if np.count_nonzero(clear):
            for i in np.nonzero(clear)[0]:
                self.score[i] += 500
                self._new_maze(i, self.rngs[i])
            self.emit("clear", clear)

    def _spawn_fruit(self, spawn: np.ndarray) -> None:
        for i in np.nonzero(spawn)[0]:
            open_cells = np.flatnonzero(~self.walls[i])
            self.fruit_pos[i] = open_cells[int(self.rngs[i].integers(len(open_cells)))]
            self.fruit_t[i] = FRUIT_STEPS
            self.fruit_next[i] = int(self.total[i] * 0.3)
        self.emit("fruit_spawn", spawn)

    def _meet(self, meet: np.ndarray, scared: np.ndarray) -> None:
        eaten = meet & scared[:, None]
        if np.count_nonzero(eaten):
            self.cpos = np.where(eaten, self.cstart, self.cpos)
            self.score += 200 * eaten.sum(1)
            self.emit("eat_chaser", eaten.sum(1))
        dead = (meet & ~scared[:, None]).any(1)
        if np.count_nonzero(dead):
            self.lives -= dead
            self.emit("death", dead)
            self._restart(dead)
            for i in np.nonzero(dead)[0]:
                self._draw_lives(i)

    # ------------------------------------------------------------------ scalar twins (single env)
    def update_one(self, action: int) -> None:
        """Scalar twin of :meth:`update` for the single game: the same rules in the same order.

        Plain Python over element 0 of the state arrays. Where ``update`` reads ``pos`` and
        ``heading`` after a rare helper that restarts the game (a cleared maze, a death), it sees the
        restarted values through the arrays it aliases; the twin re-reads them from the arrays there.
        """
        if self._tables_one is None:
            self._tables_one = (self.step_table[0].tolist(), self.exit_penalty[0].tolist())
        step_table, exit_penalty = self._tables_one
        # Player: turn as soon as the asked way is open, then move on if the way ahead is open.
        old_pos = self.pos.item()
        heading = self.turn_table.item(0, old_pos, self.dir.item(), action)
        pos = step_table[old_pos][heading]
        self.dir[0] = heading
        self.pos[0] = pos

        # Pellets.
        kind = self.pellets.item(0, pos)
        if kind:
            self._eat_one(kind, pos)
            if self._tables_one is None:  # the maze was cleared: new maze, everybody restarted
                self._tables_one = (self.step_table[0].tolist(), self.exit_penalty[0].tolist())
                step_table, exit_penalty = self._tables_one
                pos, heading = self.pos.item(), self.dir.item()

        # Chasers: greedy towards their target with probability greed, else a random open way.
        G = self.n_chasers
        u = self.rand_one(6 * G)
        u_greedy, u_move, u_dir = u[:G], u[G : 2 * G], u[2 * G :]  # u_dir[4 * g + d]
        old_c = self.cpos[0].tolist()
        cdir = self.cdir[0].tolist()
        ahead = _AHEAD[pos][heading]
        scared = self.fright.item() > 0
        # Twice the distance, negated while frightened (run away): update's dist2.
        weight = -2 if scared else 2
        greed = self.greed[0].tolist()
        speed = self.cspeed[0].tolist()
        mode = self.mode[0].tolist()  # target_sel is its one-hot: chase the player, ambush ahead, corner
        corner = self.corner[0].tolist()
        release = self.release[0].tolist()
        cpos = list(old_c)
        meet = False
        for g in range(G):
            cand = step_table[old_c[g]]  # the 4 neighbour cells
            penalty = exit_penalty[old_c[g]][cdir[g]]
            target = pos if mode[g] == 0 else ahead if mode[g] == 1 else corner[g]
            manhattan = _MANHATTAN_L[target]
            greedy = u_greedy[g] < greed[g]
            best, cd = 0.0, 0
            for d in range(4):  # argmax: the first of the highest scores
                dist2 = weight * manhattan[cand[d]] if greedy else 0
                score = u_dir[4 * g + d] - dist2 + penalty[d]
                if d == 0 or score > best:
                    best, cd = score, d
            release[g] -= 1
            if u_move[g] < (0.5 * speed[g] if scared else speed[g]) and release[g] <= 0:
                cdir[g] = cd
                cpos[g] = cand[cd]
            # Collisions: same cell, or player and chaser swapped cells.
            meet = meet or cpos[g] == pos or (cpos[g] == old_pos and old_c[g] == pos)
        self.release[0] = release
        self.cdir[0] = cdir
        self.cpos[0] = cpos
        if meet:
            self._meet_one(cpos, old_c, old_pos, pos, scared)
        if scared:
            self.fright[0] -= 1

        # Fruit.
        fruit_t = self.fruit_t.item()
        if fruit_t:
            if fruit_t > 0:
                fruit_t -= 1
                self.fruit_t[0] = fruit_t
            if fruit_t > 0 and self.fruit_pos.item() == self.pos.item():
                self.score[0] += self.fruit_value.item()
                self.fruit_t[0] = 0
                self.emit_one("fruit")

    def _eat_one(self, kind: int, pos: int) -> None:
        """Scalar twin of :meth:`_eat` (``kind`` 1 pellet, 2 power pellet, at cell ``pos``)."""
        self.pellets[0, pos] = 0
        self.left[0] -= 1
        self.score[0] += _PELLET_POINTS_L[kind]
        if kind == 1:
            self.emit_one("pellet")
        else:
            self.fright[0] = self.fright_len.item()
            self.emit_one("power")
        # Erase the pellet from the static layer.
        put_pixels(self.background, _SPOT_PIX[pos], self.packed[0, FLOOR])
        left = self.left.item()
        if left == self.fruit_next.item() and self.fruit_t.item() == 0:
            self._spawn_fruit(_ONE)
        if left == 0:
            self.score[0] += 500
            self._new_maze(0, self.rngs[0])
            self.emit_one("clear")

    def _meet_one(self, cpos: list[int], old_c: list[int], old_pos: int, pos: int, scared: bool) -> None:
        """Scalar twin of :meth:`_meet`: ``fright`` is per game, so every chaser met is eaten or kills."""
        met = [g for g, c in enumerate(cpos) if c == pos or (c == old_pos and old_c[g] == pos)]
        if scared:
            cstart = self.cstart[0].tolist()
            for g in met:
                self.cpos[0, g] = cstart[g]
            self.score[0] += 200 * len(met)
            self.emit_one("eat_chaser", len(met))
        else:
            self.lives[0] -= 1
            self.emit_one("death")
            self._restart(_ONE)
            self._draw_lives(0)

    def draw_one(self, canvas: np.ndarray) -> None:
        """Scalar twin of :meth:`draw`: static layer, then fruit, chasers and player."""
        canvas[:] = self.background
        packed = self.packed[0]
        if self.fruit_t.item():
            put_pixels(canvas, _FRUIT_PIX[self.fruit_pos.item()], packed[FRUIT_C])
        if self.fright.item():
            colors = packed[FRIGHT : FRIGHT + 1]
        else:
            colors = packed[CHASER0 : CHASER0 + self.n_chasers]
        # (16, G) pixels: put() cycles the G colours along each row, as blit_at does.
        put_pixels(canvas, _CHASER_PIX[:, self.cpos[0]], colors)
        put_pixels(canvas, _PLAYER_PIX[self.pos.item()], packed[PLAYER_C])

    def draw(self, canvas: np.ndarray) -> None:
        """Static layer, then fruit, chasers and player."""
        canvas[:] = self.background
        if np.count_nonzero(self.fruit_t):
            blit_at(
                canvas,
                FRUIT,
                CELL_PIX[self.fruit_pos][:, None],
                self.color(FRUIT_C),
                alive=None if self.num_envs == 1 else (self.fruit_t > 0)[:, None],
            )
        colors = self.packed[:, CHASER0 : CHASER0 + self.n_chasers]
        if np.count_nonzero(self.fright):
            colors = np.where((self.fright > 0)[:, None], self.packed[:, FRIGHT : FRIGHT + 1], colors)
        blit_at(canvas, CHASER, CELL_PIX[self.cpos], colors)
        blit_at(canvas, PLAYER, CELL_PIX[self.pos][:, None], self.color(PLAYER_C))


_SPOT = np.array([0, 1, 64, 65])  # a 2 x 2 block's pixel offsets on the 64-wide canvas
_PELLET_POINTS = np.array([0, 10, 50], np.int64)  # by pellet kind: none, pellet, power pellet
# Tables of the scalar twins: Python lists (indexing a list is far cheaper than an array) and
# each cell's sprite pixels on the 64-wide canvas (one row view per sprite instead of an add).
_PELLET_POINTS_L = _PELLET_POINTS.tolist()
_AHEAD = AHEAD.tolist()
_MANHATTAN_L = MANHATTAN.tolist()
_SPOT_PIX = PELLET_PIX[:, None] + _SPOT  # (cells, 4): the 2 x 2 pellet spot
_PLAYER_PIX = CELL_PIX[:, None] + PLAYER.offsets(64)  # (cells, 12)
_FRUIT_PIX = CELL_PIX[:, None] + FRUIT.offsets(64)
_CHASER_PIX = CHASER.offsets(64)[:, None] + CELL_PIX  # (16, cells): column c is a chaser at cell c
_ONE = np.ones(1, bool)  # the single game's env mask for the batched helpers of rare steps
_ONE.flags.writeable = False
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
