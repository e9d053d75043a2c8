"""Formation shooter: a Space-Invaders-like game with a march beat that speeds up as invaders fall.

A formation of invaders marches sideways and steps down at the edges; every march step is a beat
of sound, and the beat quickens as the formation thins out. The cannon fires one shot at a time,
invaders drop bombs, procedurally shaped shields erode under both, and a bonus ship crosses the
top now and then, with its own sound for as long as it flies. Every event has its own sound, drawn
once for the game (per seed with ``sound_design="per_seed"``, anew at each reset with ``"per_level"``).

Example:
    >>> import gymnasium as gym
    >>> import semi_envs
    >>> env = gym.make("SEMI/FormationShooter-AV-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs, reward, terminated, truncated, info = env.step(1)  # FIRE
    >>> info["events"]
    frozenset({'shoot'})
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from semi_envs.arcade.audio import SoundRange
from semi_envs.arcade.engine import ArcadeEnv, ArcadeGame, ArcadeVectorEnv
from semi_envs.arcade.kernels import blit, copy, emit, rand, sprite_offsets

__all__ = ["FormationShooterEnv", "FormationShooterGame", "FormationShooterVectorEnv"]

W = 64
ROWS, COLS = 5, 8  # largest formation
AH, AW = 3, 5  # invader sprite size
PLAYER_Y, PLAYER_W = 56, 5
SHIELD_Y, SHIELD_H = 47, 4
GROUND_Y = 60
UFO_Y = 3
SHOT_SPEED = 3  # <= AH, so a shot can never jump over an invader
N_BOMBS = 3
INVADERS = np.stack([  # (designs, 10, 2): every design has 10 pixels
    sprite_offsets(".###.", "#.#.#", "##.##"),
    sprite_offsets("#.#.#", "#####", ".#.#."),
    sprite_offsets("##.##", ".###.", "#.#.#"),
    sprite_offsets(".#.#.", "#####", "#.#.#"),
])
CANNON = sprite_offsets("..#..", ".###.", "#####")
UFO = sprite_offsets(".####.", "######")
SHOT = sprite_offsets("#", "#", "#")
BOMB = sprite_offsets("#", "#")
MOVE = np.array([0, 0, 1, -1, 1, -1])
FIRE = np.array([False, True, False, False, True, True])
PX_MAX = float(W - 1 - PLAYER_W)  # the cannon's rightmost column
# Palette roles.
BG, GROUND, SHIELD, CANNON_C, SHOT_C, BOMB_C, UFO_C, ROW0 = range(8)
EVENTS = ("march", "shoot", "hit", "shield", "death", "ufo", "ufo_hit", "wave")
MARCH_E, SHOOT_E, HIT_E, SHIELD_E, DEATH_E, UFO_E, UFO_HIT_E, WAVE_E = range(len(EVENTS))
# The kernel's requests (bits): repaint the static layer (lives changed), draw a new wave.
REPAINT, NEW_WAVE = 1, 2


# ---------------------------------------------------------------------- the rules (compiled)
@njit(cache=True)
def update(actions, e, s):  # noqa: ANN001, ANN201  (numba-typed: see semi_envs.arcade.kernels)
    """Cannon, shot, march, bombs, bonus ship; a cleared formation asks for a new wave."""
    for i in range(actions.shape[0]):
        if not e.active[i]:  # about to be reset
            continue
        action = actions[i]
        px = min(max(s.px[i] + MOVE[action] * s.pspeed[i], 1.0), PX_MAX)
        s.px[i] = px
        # Fire: one shot in flight at a time.
        if FIRE[action] and not s.shot_on[i]:
            s.shot_on[i] = True
            s.shot_y[i] = PLAYER_Y
            s.shot_x[i] = int(px) + PLAYER_W // 2
            emit(e, i, SHOOT_E)
        if s.shot_on[i]:
            _move_shot(i, e, s)
        # March: one step every `period` steps; the period shrinks with the invaders left.
        s.timer[i] -= 1
        if s.timer[i] <= 0 and e.lives[i] > 0:  # a lost game's formation stands still
            _march(i, e, s)
        u0, u1, u2 = rand(e, i), rand(e, i), rand(e, i)
        if u0 < s.bomb_rate[i]:  # (0 without the bombs option)
            _drop_bomb(i, u1, s)
        if s.bomb_on[i].any():
            _move_bombs(i, e, s)
        appear = not s.ufo_on[i] and u2 < s.ufo_rate[i]
        if appear or s.ufo_on[i]:
            if appear:
                right = rand(e, i) < 0.5
                s.ufo_dir[i] = 1 if right else -1
                s.ufo_x[i] = 0 if right else W - 6
            s.ufo_x[i] += s.ufo_dir[i]
            s.ufo_on[i] = 0 <= s.ufo_x[i] <= W - 6
            if s.ufo_on[i]:
                emit(e, i, UFO_E)
        if s.n_alive[i] == 0:
            e.request[i] |= NEW_WAVE
            emit(e, i, WAVE_E)


@njit(cache=True)
def _move_shot(i, e, s):  # noqa: ANN001, ANN201
    """The shot rises against the invaders, the shields and the bonus ship."""
    on = True
    y = s.shot_y[i] - SHOT_SPEED
    s.shot_y[i] = y
    x = s.shot_x[i]
    # Invaders.
    ry = y - s.fy[i]
    if 0 <= ry < s.bottom_off[i]:
        sy, sx = s.pitch[i, 0], s.pitch[i, 1]
        rx = x - s.fx[i]
        r, c = ry // sy, rx // sx
        if rx >= 0 and r < ROWS and c < COLS and ry % sy < AH and rx % sx < AW and s.alive[i, r, c]:
            s.alive[i, r, c] = False
            s.n_alive[i] -= 1
            e.score[i] += s.row_points[i, r]
            on = False
            emit(e, i, HIT_E)
            extents(i, s)
    # Shields.
    sr = y - SHIELD_Y
    if on and 0 <= sr < SHIELD_H and s.shields[i, sr, x]:
        _erode(i, sr, x, e, s)
        on = False
        emit(e, i, SHIELD_E)
    # Bonus ship.
    if on and s.ufo_on[i] and UFO_Y - 2 <= y < UFO_Y + 2 and s.ufo_x[i] <= x < s.ufo_x[i] + 6:
        e.score[i] += s.ufo_value[i]
        s.ufo_on[i] = False
        on = False
        emit(e, i, UFO_HIT_E)
    s.shot_on[i] = on and y >= 1


@njit(cache=True)
def extents(i, s):  # noqa: ANN001, ANN201
    """Recompute env ``i``'s living formation's pixel extents relative to its origin."""
    first_col, last_col, last_row = 0, COLS - 1, ROWS - 1  # (where nobody is left)
    cols = np.zeros(COLS, np.bool_)
    rows = np.zeros(ROWS, np.bool_)
    for r in range(ROWS):
        for c in range(COLS):
            if s.alive[i, r, c]:
                cols[c] = rows[r] = True
    for c in range(COLS - 1, -1, -1):
        if cols[c]:
            first_col = c
    for c in range(COLS):
        if cols[c]:
            last_col = c
    for r in range(ROWS):
        if rows[r]:
            last_row = r
    s.left_off[i] = first_col * s.pitch[i, 1]
    s.right_off[i] = last_col * s.pitch[i, 1] + AW
    s.bottom_off[i] = last_row * s.pitch[i, 0] + AH


@njit(cache=True)
def _erode(i, row, col, e, s):  # noqa: ANN001, ANN201
    """Clear shield pixel (row, col) and the one below it."""
    for rr in (row, min(row + 1, SHIELD_H - 1)):
        s.shields[i, rr, col] = False
        s.background[i, SHIELD_Y + rr, col] = e.palettes[i, BG]


@njit(cache=True)
def _march(i, e, s):  # noqa: ANN001, ANN201
    """One step sideways, or down and about at an edge; the lowest invaders at the shields win."""
    fx, fdir = s.fx[i], s.fdir[i]
    edge = fx + s.left_off[i] <= 1 if fdir < 0 else fx + s.right_off[i] >= W - 1
    if edge:
        s.fy[i] += 2
        s.fdir[i] = -fdir
    else:
        s.fx[i] = fx + fdir
    # The beat quickens: the next march comes after period * (invaders left / invaders at start).
    n_alive = s.n_alive[i]
    s.timer[i] = max(1, -(-s.period[i] * n_alive // max(s.n_total[i], 1)))
    if n_alive > 0:
        emit(e, i, MARCH_E)
        if s.fy[i] + s.bottom_off[i] >= SHIELD_Y:  # invasion: the game is lost
            e.lives[i] = 0
            emit(e, i, DEATH_E)


@njit(cache=True)
def _drop_bomb(i, u, s):  # noqa: ANN001, ANN201
    """The lowest invader of column ``u * COLS`` drops a bomb into a free slot (if both exist)."""
    col = min(int(u * COLS), COLS - 1)
    row = -1
    for r in range(ROWS):
        if s.alive[i, r, col]:
            row = r
    if row < 0:
        return
    for slot in range(N_BOMBS):
        if not s.bomb_on[i, slot]:
            s.bomb_on[i, slot] = True
            s.bomb_y[i, slot] = s.fy[i] + row * s.pitch[i, 0] + AH
            s.bomb_x[i, slot] = s.fx[i] + col * s.pitch[i, 1] + AW // 2
            return


@njit(cache=True)
def _move_bombs(i, e, s):  # noqa: ANN001, ANN201
    """Bombs fall; they erode shields (all tested before any erodes) or hit the cannon."""
    on = s.bomb_on[i].copy()
    ys = np.empty(N_BOMBS, np.int64)  # the bombs' lower pixels
    for k in range(N_BOMBS):
        if on[k]:
            s.bomb_y[i, k] += s.bomb_speed[i]
        ys[k] = int(s.bomb_y[i, k]) + 1
    xs = s.bomb_x[i]
    hit = np.zeros(N_BOMBS, np.bool_)
    for k in range(N_BOMBS):
        hit[k] = on[k] and 0 <= ys[k] - SHIELD_Y < SHIELD_H and s.shields[i, ys[k] - SHIELD_Y, xs[k]]
    if hit.any():
        for k in range(N_BOMBS):
            if hit[k]:
                _erode(i, ys[k] - SHIELD_Y, xs[k], e, s)
                on[k] = False
        emit(e, i, SHIELD_E)
    px = int(s.px[i])
    for k in range(N_BOMBS):
        if on[k] and PLAYER_Y <= ys[k] < PLAYER_Y + 3 and px <= xs[k] < px + PLAYER_W:
            e.lives[i] -= 1
            emit(e, i, DEATH_E)
            on[:] = False
            s.px[i] = float((W - PLAYER_W) // 2)
            e.request[i] |= REPAINT
            break
    for k in range(N_BOMBS):
        s.bomb_on[i, k] = on[k] and ys[k] < GROUND_Y


@njit(cache=True)
def draw(canvas, e, s):  # noqa: ANN001, ANN201
    """Background (shields, ground, lives), invaders, bonus ship, shot, bombs, cannon."""
    for i in range(canvas.shape[0]):
        c, pal = canvas[i], e.palettes[i]
        copy(c, s.background[i])
        design = INVADERS[s.design[i]]
        for r in range(ROWS):
            for col in range(COLS):
                if s.alive[i, r, col]:
                    y, x = s.fy[i] + r * s.pitch[i, 0], s.fx[i] + col * s.pitch[i, 1]
                    blit(c, design, y, x, pal[ROW0 + r])
        if s.ufo_on[i]:
            blit(c, UFO, UFO_Y, s.ufo_x[i], pal[UFO_C])
        if s.shot_on[i]:
            blit(c, SHOT, max(s.shot_y[i], 0), s.shot_x[i], pal[SHOT_C])
        for k in range(N_BOMBS):
            if s.bomb_on[i, k]:
                blit(c, BOMB, int(s.bomb_y[i, k]), s.bomb_x[i, k], pal[BOMB_C])
        blit(c, CANNON, PLAYER_Y, int(s.px[i]), pal[CANNON_C])


class FormationShooterGame(ArcadeGame):
    """Batch-native formation shooter (see the module docstring).

    Generation parameters drawn at each reset and at each new wave (per env): palette; formation
    of 3-5 rows by 5-8 columns at a 6-7 px column and 5-6 px row pitch, starting 8-13 px from the
    top; one invader design of four; points per row (30 for the top row, 20 for the next two, 10
    below); march period 5-9 steps at full strength (the period shrinks in proportion to the
    invaders left, down to 1 step); bomb rate 0.03-0.08 per step, bomb speed 1-2 px per step;
    bonus-ship rate 0.002-0.006 per step and value 50-300; 3-4 shields 6-9 px wide with random
    notches; cannon speed 1.5-2.5 px per step; sound design of every event (once for the game unless
    ``sound_design`` says otherwise) (march: a low
    square or tone 80-220 Hz; shoot: falling chirp; hit: noise burst; death: long noise or falling
    chirp; ufo: a sustained warbling loop; ufo_hit: rising chirp; shield: a soft click; wave: tone).
    The rules are :func:`update` and :func:`draw`.
    """

    actions = ("NOOP", "FIRE", "RIGHT", "LEFT", "RIGHTFIRE", "LEFTFIRE")
    events = EVENTS
    sounds = {
        "march": SoundRange(kinds=("square", "tone"), freq=(80.0, 220.0), duration=(0.03, 0.05), gain=(0.35, 0.5), partials=(3, 6)),
        "shoot": SoundRange(kinds=("chirp",), freq=(1200.0, 3000.0), sweep=(0.3, 0.6), duration=(0.02, 0.04), gain=(0.3, 0.45)),
        "hit": SoundRange(kinds=("noise",), freq=(600.0, 2500.0), sweep=(1.5, 3.0), duration=(0.03, 0.06), gain=(0.4, 0.6)),
        "shield": SoundRange(kinds=("click",), freq=(1000.0, 4000.0), duration=(0.002, 0.006), gain=(0.15, 0.3)),
        "death": SoundRange(kinds=("noise", "chirp"), freq=(150.0, 600.0), sweep=(0.2, 0.5), duration=(0.055, 0.064), gain=(0.6, 0.85)),
        "ufo": SoundRange(kinds=("tone", "square"), freq=(500.0, 1500.0), gain=(0.15, 0.3), partials=(2, 4), sustain=True),
        "ufo_hit": SoundRange(kinds=("chirp",), freq=(400.0, 900.0), sweep=(2.0, 4.0), duration=(0.05, 0.064), gain=(0.4, 0.6)),
        "wave": SoundRange(kinds=("tone",), freq=(300.0, 700.0), duration=(0.05, 0.064), gain=(0.4, 0.6), partials=(2, 5)),
    }
    n_colors = ROW0 + ROWS
    start_lives = 3
    option_defaults: dict[str, Any] = {"bombs": True}

    def validate_options(self, opts: dict[str, Any]) -> None:
        """``bombs`` (whether invaders shoot back) must be a bool."""
        if not isinstance(opts["bombs"], (bool, np.bool_)):
            raise TypeError(f"bombs={opts['bombs']!r} must be True or False")

    state = {
        "alive": ((ROWS, COLS), bool),
        "row_points": (ROWS, np.int64),
        "pitch": (2, np.int64),  # (row pitch, column pitch)
        "fy": np.int64,  # the formation's origin
        "fx": np.int64,
        "fdir": np.int64,
        "timer": np.int64,
        "period": np.int64,
        "n_total": np.int64,
        "n_alive": np.int64,
        "design": np.int64,
        "px": float,
        "pspeed": float,
        "shot_on": bool,
        "shot_y": np.int64,
        "shot_x": np.int64,
        "bomb_on": (N_BOMBS, bool),
        "bomb_y": (N_BOMBS, float),
        "bomb_x": (N_BOMBS, np.int64),
        "bomb_rate": float,
        "bomb_speed": float,
        "ufo_on": bool,
        "ufo_x": np.int64,
        "ufo_dir": np.int64,
        "ufo_rate": float,
        "ufo_value": np.int64,
        "shields": ((SHIELD_H, W), bool),
        "background": ((W, W, 3), np.uint8),  # static layer: shields, ground, lives
        # Pixel extents of the living formation relative to its origin (updated on hits/waves).
        "left_off": np.int64,
        "right_off": np.int64,
        "bottom_off": np.int64,
    }
    update_kernel = update
    draw_kernel = draw

    def generate(self, i: int, rng: np.random.Generator) -> None:
        """Draw env ``i``'s parameters, shields and first wave."""
        self.pspeed[i] = rng.uniform(1.5, 2.5)
        self.bomb_rate[i] = rng.uniform(0.03, 0.08) if self.opts["bombs"] else 0.0
        self.bomb_speed[i] = rng.uniform(1.0, 2.0)
        self.ufo_rate[i] = rng.uniform(0.002, 0.006)
        self.ufo_value[i] = 50 * rng.integers(1, 7)
        self.px[i] = (W - PLAYER_W) // 2
        self.shot_on[i] = False
        self.bomb_on[i] = False
        self.ufo_on[i] = False
        # Shields: 3-4 notched blocks spread over the width.
        grid = np.zeros((SHIELD_H, W), bool)
        n = int(rng.integers(3, 5))
        for k in range(n):
            width = int(rng.integers(6, 10))
            x0 = int((k + 0.5) * W / n - width / 2)
            grid[:, x0 : x0 + width] = True
            grid[0, x0] = grid[0, x0 + width - 1] = False
            notch = int(rng.integers(0, width // 2))
            grid[SHIELD_H - 2 :, x0 + width // 2 - notch // 2 : x0 + width // 2 + (notch + 1) // 2] = False
        self.shields[i] = grid
        self._new_wave(i, rng)
        self._draw_static(i)

    def _new_wave(self, i: int, rng: np.random.Generator) -> None:
        rows, cols = int(rng.integers(3, ROWS + 1)), int(rng.integers(5, COLS + 1))
        sy, sx = int(rng.integers(5, 7)), int(rng.integers(6, 8))
        self.pitch[i] = (sy, sx)
        alive = np.zeros((ROWS, COLS), bool)
        alive[:rows, :cols] = True
        self.alive[i] = alive
        self.row_points[i] = np.where(np.arange(ROWS) == 0, 30, np.where(np.arange(ROWS) < 3, 20, 10))
        self.fy[i] = int(rng.integers(8, 14))
        self.fx[i] = (W - (cols - 1) * sx - AW) // 2
        self.fdir[i] = 1 if rng.uniform() < 0.5 else -1
        self.period[i] = self.timer[i] = int(rng.integers(5, 10))
        self.n_total[i] = self.n_alive[i] = rows * cols
        self.design[i] = int(rng.integers(len(INVADERS)))
        extents(i, self.s)

    def _draw_static(self, i: int) -> None:
        pal = self.palettes[i]
        bg = self.background[i]
        bg[:] = pal[BG]
        bg[GROUND_Y] = pal[GROUND]
        bg[SHIELD_Y : SHIELD_Y + SHIELD_H][self.shields[i]] = pal[SHIELD]
        for k in range(int(max(self.lives[i], 0))):
            bg[62:64, 2 + 4 * k : 4 + 4 * k] = pal[CANNON_C]

    def on_request(self, i: int, code: int, rng: np.random.Generator) -> None:
        """The kernel's requests: repaint the static layer (a life lost), draw the next wave."""
        if code & REPAINT:
            self._draw_static(i)
        if code & NEW_WAVE:
            self._new_wave(i, rng)


_DOC_TABLES = """
    ## Observation Space

    | Key | Shape | Dtype | Description |
    |-----|-------|-------|-------------|
    | `image` | `(image_size, image_size, 3)` (default `(64, 64, 3)`) | uint8 | formation, shields, cannon; lives as marks on the bottom rows |
    | `audio` | `(1024,)`, or `(K, 1024)` with `audio_history=K` | float32 in [-1, 1] | 64 ms at 16 kHz: this step's event sounds; silence if none (the bonus ship's loop plays while it flies) |

    ## Action Space

    `Discrete(6)`:

    | Action | Meaning |
    |--------|---------|
    | 0 | NOOP |
    | 1 | FIRE (one shot in flight at a time) |
    | 2 | RIGHT |
    | 3 | LEFT |
    | 4 | RIGHTFIRE |
    | 5 | LEFTFIRE |

    ## Rewards

    | Event (`info["events"]`) | Reward | Sound |
    |-------|--------|-------|
    | `hit` (invader destroyed) | 30 top row, 20 rows 2-3, 10 below | noise burst |
    | `ufo_hit` (bonus ship destroyed) | 50-300 (drawn per reset) | rising chirp |
    | `march` (formation steps) | 0 | low beat, quickening as invaders fall |
    | `shoot` | 0 | falling chirp |
    | `shield` (a shot or bomb erodes a shield) | 0 | soft click |
    | `ufo` (every step the bonus ship flies) | 0 | sustained loop |
    | `death` (bombed, or invaded) | 0, loses a life (invasion: all) | long noise or chirp |
    | `wave` (formation cleared, a new one follows) | 0 | tone |

    The reward is the change of `info["score"]`. An episode ends when the 3 lives are lost or
    the formation reaches the shields (`terminated`), or after 4,000 steps (`truncated`).
"""


class FormationShooterEnv(ArcadeEnv):
    """``SEMI/FormationShooter-AV-v0``: Space-Invaders-like, a march beat that speeds up, a bonus ship."""

    __doc__ = (__doc__ or "") + _DOC_TABLES
    game_class = FormationShooterGame


class FormationShooterVectorEnv(ArcadeVectorEnv):
    """Batched ``SEMI/FormationShooter-AV-v0`` (``gymnasium.make_vec``'s vector entry point)."""

    __doc__ = (__doc__ or "") + _DOC_TABLES
    game_class = FormationShooterGame
