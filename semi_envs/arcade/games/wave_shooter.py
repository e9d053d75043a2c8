"""Wave shooter: waves of raiders come from above and bomb the buildings you protect (Air Raid / Assault).

The player's cannon slides along a line above 2-4 buildings and shoots upwards. Raiders arrive in
waves from above the screen, settle into a band, drift sideways (dropping lower at each bounce) and
drop bombs. A bomb that reaches a building damages it; one that hits the cannon costs a life.
Clearing a wave pays a bonus for every building storey still standing, and the next wave comes
faster. The game ends when the lives are gone or every building has fallen.

Every event has its own sound, drawn once for the game (see ``sound_design``): firing, a raider destroyed, a bomb dropped,
a building damaged, a building destroyed, the cannon destroyed, a new wave. A step without an
event is silent.

Example:
    >>> env = WaveShooterEnv()  # or gymnasium.make("SEMI/WaveShooter-AV-v0") after ``import semi_envs``
    >>> obs, info = env.reset(seed=0)
    >>> obs, reward, terminated, truncated, info = env.step(1)  # FIRE
    >>> info["events"]
    frozenset({'shot'})
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from semi_envs.arcade.audio import SoundRange
from semi_envs.arcade.engine import ArcadeEnv, ArcadeGame, ArcadeVectorEnv
from semi_envs.arcade.kernels import blit, copy, emit, rand, sprite_offsets

__all__ = ["WaveShooterEnv", "WaveShooterGame", "WaveShooterVectorEnv"]

NOOP, FIRE, RIGHT, LEFT, RIGHTFIRE, LEFTFIRE = range(6)
N_ENEMIES = 8  # enemy slots; each owns one bomb slot
MAX_BUILDINGS = 4
MAX_HP = 4
# Layout of the 64 x 64 canvas (rows).
HUD_Y = 1
BAND_TOP, BAND_BOTTOM = 6, 38  # raiders hover in this band
PLAYER_Y = 48  # cannon rows 48..50
GROUND_Y = 55  # bombs at or below this row reach the buildings / the ground
X_MIN, X_MAX = 1, 58  # left column range of 5-wide sprites
# Palette roles.
SKY, GROUND, BUILDING, PLAYER, SHOT, ENEMY, BOMB, HUD = range(8)

CANNON = sprite_offsets("..#..", ".###.", "#####")
RAIDERS = (
    sprite_offsets("#.#.#", "#####", ".#.#."),
    sprite_offsets(".###.", "#####", "#...#"),
    sprite_offsets("##.##", ".###.", "..#.."),
)
BOMB_SPRITE = sprite_offsets("#", "#")
SHOT_SPRITE = sprite_offsets("#", "#", "#")
MOVE = np.array([0.0, 0.0, 1.0, -1.0, 1.0, -1.0])
FIRES = np.array([False, True, False, False, True, True])
EVENTS = ("shot", "hit", "bomb", "damage", "destroyed", "death", "wave")
SHOT_E, HIT_E, BOMB_E, DAMAGE_E, DESTROYED_E, DEATH_E, WAVE_E = range(len(EVENTS))
REPAINT = 1  # the kernel's request: a life lost or a building hit, repaint the static layer


# ---------------------------------------------------------------------- the rules (compiled)
@njit(cache=True)
def spawn_wave(i, u, s):  # noqa: ANN001, ANN201
    """A new wave in env ``i`` from ``4 + N_ENEMIES`` uniforms ``u``: size, shape, direction, drop, places."""
    n = 3 + min(int(u[0] * (N_ENEMIES - 2)), N_ENEMIES - 3)
    s.kind[i] = min(int(u[1] * len(RAIDERS)), 2)
    direction = -1.0 if u[2] < 0.5 else 1.0
    s.vx[i] = direction * s.speed[i] * math.pow(1.1, float(min(s.wave[i], 10)))
    s.drop[i] = 1.0 + 2.0 * u[3]
    spacing = 52.0 / n
    for j in range(N_ENEMIES):
        x = X_MIN + 1 + spacing * j + u[4 + j] * max(spacing - 6.0, 0.0)
        rank = 0  # entry order: who comes down first (the rank of u[4 + j], ties by slot)
        for k in range(N_ENEMIES):
            if u[4 + k] < u[4 + j] or (u[4 + k] == u[4 + j] and k < j):
                rank += 1
        s.ex[i, j] = min(max(x, X_MIN), X_MAX)
        s.ey[i, j] = -4.0 - 5.0 * rank
        s.alive[i, j] = j < n


@njit(cache=True)
def update(actions, e, s):  # noqa: ANN001, ANN201  (numba-typed: see semi_envs.arcade.kernels)
    """Move cannon, shot, raiders and bombs; resolve hits; next wave when one is cleared."""
    for i in range(actions.shape[0]):
        if not e.active[i]:  # about to be reset
            continue
        action = actions[i]
        # Cannon and shot.
        px = min(max(s.px[i] + MOVE[action] * s.player_v[i], X_MIN), X_MAX)
        s.px[i] = px
        flying = s.shot[i]
        if FIRES[action] and not flying:
            s.sx[i] = px + 2
            s.sy[i] = float(PLAYER_Y - 3)
            s.shot[i] = True
            emit(e, i, SHOT_E)
        old_sy = s.sy[i]
        if flying:
            s.sy[i] -= 4.0
            s.shot[i] = s.sy[i] >= 0

        # Raiders: come down into the band, drift, drop at each bounce.
        entering = s.ey[i] < BAND_TOP  # (slots,), before this step's moves
        vx = s.vx[i]
        bounce = False
        for j in range(N_ENEMIES):
            if entering[j] and s.alive[i, j]:
                s.ey[i, j] += 1.5
            nx = s.ex[i, j] + vx
            bounce = bounce or (s.alive[i, j] and (nx < X_MIN or nx > X_MAX))
            s.ex[i, j] = min(max(nx, X_MIN), X_MAX)
        if bounce:
            s.vx[i] = -vx
            for j in range(N_ENEMIES):
                if not entering[j]:
                    s.ey[i, j] = min(s.ey[i, j] + s.drop[i], BAND_BOTTOM)

        # Shot against raiders (swept over the rows the shot crossed this step): the first slot hit.
        if s.shot[i]:
            column, sy = math.floor(s.sx[i]), s.sy[i]
            for j in range(N_ENEMIES):
                ey = s.ey[i, j]
                if s.alive[i, j] and 0 <= column - math.floor(s.ex[i, j]) <= 4 and ey + 2 >= sy and ey <= old_sy + 2:
                    s.alive[i, j] = False
                    s.shot[i] = False
                    e.score[i] += 10 * (1 + s.kind[i])
                    emit(e, i, HIT_E)
                    break

        # Bombs: dropped by settled raiders with a free bomb slot, when the clock is due (random
        # numbers are drawn only then). A bomb dropped now moves from the next step.
        falling = s.bomb[i].copy()
        s.bomb_clock[i] -= 1.0
        if s.bomb_clock[i] <= 0:
            _drop_bomb(i, entering, e, s)
        if falling.any():
            hurt = False
            pxi = math.floor(px)
            for j in range(N_ENEMIES):
                if falling[j]:
                    s.by[i, j] += s.bomb_v[i]
            for j in range(N_ENEMIES):  # bomb against the cannon
                y = s.by[i, j]
                if s.bomb[i, j] and y + 1 >= PLAYER_Y and y <= PLAYER_Y + 2 and pxi <= s.bx[i, j] <= pxi + 4:
                    hurt = True
                    e.lives[i] -= 1
                    s.bomb[i] = False  # a destroyed cannon clears the sky of bombs
                    emit(e, i, DEATH_E)
                    break
            landed = s.bomb[i] & (s.by[i] + 1 >= GROUND_Y)  # bombs reaching the buildings or the ground
            if landed.any():
                hurt = _land(i, landed, e, s) or hurt
            if hurt:
                e.request[i] = REPAINT

        # Wave cleared (and the game not over): a bonus per standing storey, then the next wave.
        if not s.alive[i].any() and not e.terminated[i]:
            e.score[i] += 5 * s.hp[i].sum()
            s.wave[i] += 1
            u = np.empty(4 + N_ENEMIES)
            for k in range(u.size):
                u[k] = rand(e, i)
            spawn_wave(i, u, s)
            emit(e, i, WAVE_E)


@njit(cache=True)
def _drop_bomb(i, entering, e, s):  # noqa: ANN001, ANN201
    """One settled raider with a free bomb slot drops a bomb (nobody can: the clock stays due)."""
    n = 0
    for j in range(N_ENEMIES):
        n += s.alive[i, j] and not s.bomb[i, j] and not entering[j]
    if n == 0:
        return
    which = min(int(rand(e, i) * n), n - 1)
    for j in range(N_ENEMIES):
        if s.alive[i, j] and not s.bomb[i, j] and not entering[j]:
            if which == 0:
                break
            which -= 1
    s.bomb[i, j] = True
    s.bx[i, j] = math.floor(s.ex[i, j]) + 2
    s.by[i, j] = s.ey[i, j] + 3
    # Next drop after a uniform wait with mean 1 / (p_bomb * raiders able to drop).
    mean = 1.0 / (s.p_bomb[i] * n)
    s.bomb_clock[i] = 1.0 + 2.0 * mean * rand(e, i)
    emit(e, i, BOMB_E)


@njit(cache=True)
def _land(i, landed, e, s):  # noqa: ANN001, ANN201
    """Bombs ``landed`` hit the buildings under them (or the ground); return whether a building was hit."""
    standing = s.hp[i].sum()
    damaged = False
    fallen = 0
    for k in range(MAX_BUILDINGS):
        if s.hp[i, k] > 0:
            damage = 0
            for j in range(N_ENEMIES):
                damage += landed[j] and s.bld_x0[i, k] <= s.bx[i, j] < s.bld_x1[i, k]
            if damage:
                damaged = True
                s.hp[i, k] = max(s.hp[i, k] - damage, 0)
                fallen += s.hp[i, k] == 0
    if damaged:
        emit(e, i, DAMAGE_E)
    if fallen:
        emit(e, i, DESTROYED_E, fallen)
    for j in range(N_ENEMIES):
        if landed[j]:
            s.bomb[i, j] = False
    if s.hp[i].sum() == 0 and standing > 0:
        e.terminated[i] = True
    return damaged


@njit(cache=True)
def draw(canvas, e, s):  # noqa: ANN001, ANN201
    """Static layer (sky, buildings, lives), then raiders, bombs, shot and cannon."""
    for i in range(canvas.shape[0]):
        c, pal = canvas[i], e.palettes[i]
        copy(c, s.background[i])
        raider = RAIDERS[s.kind[i]]
        for j in range(N_ENEMIES):
            if s.alive[i, j] and s.ey[i, j] >= 0:  # raiders show once fully on screen
                blit(c, raider, int(s.ey[i, j]), int(s.ex[i, j]), pal[ENEMY])
        for j in range(N_ENEMIES):
            if s.bomb[i, j]:
                blit(c, BOMB_SPRITE, int(s.by[i, j]), int(s.bx[i, j]), pal[BOMB])
        if s.shot[i]:
            blit(c, SHOT_SPRITE, int(s.sy[i]), int(s.sx[i]), pal[SHOT])
        blit(c, CANNON, PLAYER_Y, int(s.px[i]), pal[PLAYER])


class WaveShooterGame(ArcadeGame):
    """Batch-native wave shooter (see the module docstring).

    Generation parameters drawn at each reset (per env): palette; every event's sound (per seed
    drawn once for the game unless ``sound_design`` says otherwise; kinds,
    pitch, sweep, duration and gain within the ranges of :attr:`sounds`); 2-``max_buildings``
    buildings, 5-9 px wide, at random non-overlapping places, each with 2-4 storeys; raider speed
    0.5-0.9 px/step; bomb rate ``r`` 0.010-0.025 per raider and step (when a bomb falls, the wait
    for the next is drawn uniform in ``[1, 1 + 2 / (r * raiders able to drop)]`` steps), the first
    bomb after 5-30 steps; bomb speed 1.2-2.0 px/step; cannon speed 1.5-2.5 px/step; the first wave. Each wave (drawn while playing from the env's
    own generator) has 3-8 raiders of one of three shapes, an entry order, a direction and a
    drop per bounce of 1-3 px; every wave is 10% faster than the one before. The rules are
    :func:`update` and :func:`draw`.
    """

    actions = ("NOOP", "FIRE", "RIGHT", "LEFT", "RIGHTFIRE", "LEFTFIRE")
    events = EVENTS
    sounds = {
        "shot": SoundRange(kinds=("chirp",), freq=(900.0, 2500.0), sweep=(0.3, 0.6), duration=(0.02, 0.04)),
        "hit": SoundRange(kinds=("noise",), freq=(1500.0, 5000.0), sweep=(1.5, 2.5), duration=(0.03, 0.06)),
        "bomb": SoundRange(kinds=("square", "tone"), freq=(150.0, 400.0), duration=(0.02, 0.04), gain=(0.2, 0.4)),
        "damage": SoundRange(kinds=("noise",), freq=(200.0, 700.0), sweep=(1.5, 3.0), duration=(0.03, 0.06)),
        "destroyed": SoundRange(kinds=("chirp",), freq=(300.0, 800.0), sweep=(0.2, 0.4), duration=(0.05, 0.064)),
        "death": SoundRange(kinds=("noise", "chirp"), freq=(80.0, 300.0), sweep=(0.3, 3.0), duration=(0.05, 0.064),
                            gain=(0.5, 0.8)),
        "wave": SoundRange(kinds=("tone", "square"), freq=(500.0, 1400.0), duration=(0.04, 0.064), partials=(2, 5)),
    }  # fmt: skip
    n_colors = 8
    start_lives = 3
    option_defaults: dict[str, Any] = {"max_buildings": 4}

    def validate_options(self, opts: dict[str, Any]) -> None:
        """``max_buildings`` must be an int in [2, 4]."""
        m = opts["max_buildings"]
        if (
            not isinstance(m, (int, np.integer))
            or isinstance(m, bool)
            or not 2 <= m <= MAX_BUILDINGS
        ):
            raise ValueError(f"max_buildings={m!r} must be an int in [2, {MAX_BUILDINGS}]")

    state = {
        "ex": (N_ENEMIES, float),
        "ey": (N_ENEMIES, float),
        "alive": (N_ENEMIES, bool),
        "vx": float,  # the wave's horizontal speed (signed)
        "drop": float,  # px down per bounce
        "kind": np.int64,  # raider shape of the wave
        "bx": (N_ENEMIES, float),  # each raider's bomb
        "by": (N_ENEMIES, float),
        "bomb": (N_ENEMIES, bool),
        "px": float,
        "sx": float,
        "sy": float,
        "shot": bool,
        "bld_x0": (MAX_BUILDINGS, np.int64),
        "bld_x1": (MAX_BUILDINGS, np.int64),  # == x0 for absent buildings
        "hp": (MAX_BUILDINGS, np.int64),
        "speed": float,
        "p_bomb": float,
        "bomb_clock": float,
        "bomb_v": float,
        "player_v": float,
        "wave": np.int64,
        "background": ((64, 64, 3), np.uint8),
    }
    update_kernel = update
    draw_kernel = draw

    def generate(self, i: int, rng: np.random.Generator) -> None:
        """Draw env ``i``'s buildings, speeds and first wave."""
        n_b = int(rng.integers(2, self.opts["max_buildings"] + 1))
        widths = rng.integers(5, 10, size=n_b)
        free = 62 - widths.sum()
        gaps = rng.dirichlet(np.ones(n_b + 1)) * (free - n_b)
        x = 1.0
        self.bld_x0[i] = self.bld_x1[i] = 0
        self.hp[i] = 0
        for k in range(n_b):
            x += gaps[k] + 1
            self.bld_x0[i, k] = int(x)
            self.bld_x1[i, k] = int(x) + widths[k]
            x += widths[k]
        self.hp[i, :n_b] = rng.integers(2, MAX_HP + 1, size=n_b)
        self.speed[i] = rng.uniform(0.5, 0.9)
        self.p_bomb[i] = rng.uniform(0.010, 0.025)
        self.bomb_clock[i] = rng.uniform(5.0, 30.0)
        self.bomb_v[i] = rng.uniform(1.2, 2.0)
        self.player_v[i] = rng.uniform(1.5, 2.5)
        self.px[i] = 30.0
        self.shot[i] = False
        self.bomb[i] = False
        self.wave[i] = 0
        spawn_wave(i, rng.random(4 + N_ENEMIES), self.s)
        self._paint_background(i)

    def _paint_background(self, i: int) -> None:
        """Static layer of env ``i``: sky, ground, buildings by standing storeys, lives."""
        pal = self.palettes[i]
        bg = self.background[i]
        bg[:] = pal[SKY]
        bg[GROUND_Y + 7 :] = pal[GROUND]
        for k in range(MAX_BUILDINGS):
            x0, x1 = self.bld_x0[i, k], self.bld_x1[i, k]
            for storey in range(int(self.hp[i, k])):
                y0 = GROUND_Y + 5 - 2 * storey
                bg[y0 : y0 + 2, x0:x1] = pal[BUILDING]
        for life in range(min(int(self.lives[i]), 5)):
            bg[HUD_Y, 1 + 3 * life : 3 + 3 * life] = pal[HUD]

    def on_request(self, i: int, code: int, rng: np.random.Generator) -> None:
        """A life lost or a building hit: repaint env ``i``'s static layer."""
        self._paint_background(i)


_DOC_TABLES = """
    ## Observation Space

    | Key | Shape | Dtype | Description |
    |-----|-------|-------|-------------|
    | `image` | `(image_size, image_size, 3)` (default `(64, 64, 3)`) | uint8 | the 64 x 64 canvas, nearest-neighbour resized |
    | `audio` | `(1024,)`, or `(K, 1024)` with `audio_history=K` | float32 in [-1, 1] | 64 ms at 16 kHz: the sounds of this step's events, mixed; silence when nothing happened |

    ## Action Space

    `Discrete(6)`:

    | Action | Meaning |
    |--------|---------|
    | 0 | NOOP |
    | 1 | FIRE (one shot on screen at a time) |
    | 2 | RIGHT |
    | 3 | LEFT |
    | 4 | RIGHTFIRE |
    | 5 | LEFTFIRE |

    ## Rewards

    | Event | Reward |
    |-------|--------|
    | raider destroyed | 10, 20 or 30 (by the wave's raider shape) |
    | wave cleared | 5 per building storey still standing |
    | anything else | 0 |

    The reward is the change of `info["score"]`. An episode ends (`terminated`) when the 3 lives
    are lost or every building has fallen, or is truncated after 4,000 steps. `info["events"]`
    lists this step's events among `shot`, `hit`, `bomb`, `damage`, `destroyed`, `death` and
    `wave`; each has its own sound.
"""


class WaveShooterEnv(ArcadeEnv):
    """``SEMI/WaveShooter-AV-v0``: protect the buildings from waves of bombing raiders (Air Raid / Assault)."""

    __doc__ = (__doc__ or "") + _DOC_TABLES
    game_class = WaveShooterGame


class WaveShooterVectorEnv(ArcadeVectorEnv):
    """Batched ``SEMI/WaveShooter-AV-v0`` (``gymnasium.make_vec``'s vector entry point)."""

    __doc__ = (__doc__ or "") + _DOC_TABLES
    game_class = WaveShooterGame
