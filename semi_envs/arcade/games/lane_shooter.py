"""Lane shooter: a ship on five beams shoots what comes down them (Beam Rider), with an engine hum.

The ship sits at the bottom of five beams that converge towards the horizon and hops from beam to
beam. Saucers come down the beams (shoot them) and so do rocks (they cannot be destroyed: dodge
them, a shot bounces off). Whatever reaches the ship in its beam costs a life. Destroying the
sector's quota of saucers clears the sector: a bonus, and the next sector is faster.

This is the paper's **"constant sound pattern"** failure mode: whenever the ship moves, a
sustained engine hum (drawn per seed) fills the whole step window, whatever else happens, so
most of the audio says "the agent moved" rather than what happened. Apart from the hum, every
event has its own sound and a step without an event or a move is silent.

Example:
    >>> env = LaneShooterEnv()  # or gymnasium.make("SEMI/LaneShooter-AV-v0") after ``import semi_envs``
    >>> obs, info = env.reset(seed=0)
    >>> obs, reward, terminated, truncated, info = env.step(2)  # RIGHT: the ship starts moving
    >>> info["events"]
    frozenset({'engine'})
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from semi_envs.arcade.audio import SoundRange
from semi_envs.arcade.engine import ArcadeEnv, ArcadeGame, ArcadeVectorEnv
from semi_envs.arcade.kernels import blit, copy, emit, rand, sprite_offsets

__all__ = ["LaneShooterEnv", "LaneShooterGame", "LaneShooterVectorEnv", "lane_x"]

NOOP, FIRE, RIGHT, LEFT = range(4)
N_LANES = 5
N_ENEMIES = 6
HORIZON_Y, BOTTOM_Y = 6, 60
SHIP_Y = 52  # ship rows 52..54
HIT_Y = 49  # an enemy whose top reaches this row in the ship's beam hits it
SAUCER, ROCK = 0, 1
# Palette roles.
SPACE, BEAM, SHIP, SHOT, SAUCER_C, ROCK_C, HUD = range(7)

SHIP_SPRITE = sprite_offsets("..#..", ".###.", "##.##")
SAUCER_SPRITE = sprite_offsets(".###.", "#####", ".#.#.")
ROCK_SPRITE = sprite_offsets(".##.", "####", ".##.")
SHOT_SPRITE = sprite_offsets("#", "#")
EVENTS = ("engine", "shot", "hit", "block", "death", "sector")
ENGINE_E, SHOT_E, HIT_E, BLOCK_E, DEATH_E, SECTOR_E = range(len(EVENTS))
REPAINT = 1  # the kernel's request: lives or sector changed, repaint the static layer


def lane_x(lane: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
    """Column of the centre of (fractional) beam ``lane`` at row ``y``: the beams converge upwards."""
    depth = (np.asarray(y, np.float64) - HORIZON_Y) / (BOTTOM_Y - HORIZON_Y)
    return 32.0 + (np.asarray(lane, np.float64) - 2.0) * (2.5 + 9.5 * np.clip(depth, 0.0, 1.0))


_SHIP_DX = lane_x(np.arange(N_LANES), SHIP_Y + 1)


_HOP = np.array([0.0, 0.0, 1.0, -1.0])  # beam change per action
_HOP_TO = np.minimum(np.maximum(np.arange(N_LANES)[:, None] + _HOP, 0), N_LANES - 1)  # (beam, action) -> beam
_ACCEL = 1.4 / (BOTTOM_Y - HORIZON_Y)
_ROWS = np.arange(BOTTOM_Y + 8)
_ENEMY_X = (
    np.round(lane_x(np.arange(N_LANES)[:, None], _ROWS[None, :] + 1)).astype(np.intp) - 2
)  # (lane, row)
_SHIP_SPREAD = float(lane_x(1.0, SHIP_Y + 1) - lane_x(0.0, SHIP_Y + 1))  # px per beam at the ship
_SHIP_X0 = float(lane_x(0.0, SHIP_Y + 1)) - 2  # the ship sprite's left column on beam 0
_SHOT_X = np.round(lane_x(np.arange(N_LANES)[:, None], _ROWS[None, :])).astype(np.intp)




# ---------------------------------------------------------------------- the rules (compiled)
@njit(cache=True)
def update(actions, e, s):  # noqa: ANN001, ANN201  (numba-typed: see semi_envs.arcade.kernels)
    """Hop between beams (hum), fire, move enemies, resolve hits; sector end at the quota."""
    for i in range(actions.shape[0]):
        if not e.active[i]:  # about to be reset
            continue
        action = actions[i]
        # Hopping: a new hop only from rest; the hum sounds in every step the ship moves.
        pos, target = s.pos[i], s.target[i]
        if pos == target:
            target = _HOP_TO[int(target), action]
            s.target[i] = target
        delta = target - pos
        if delta != 0:
            hop_v = s.hop_v[i]
            if abs(delta) <= hop_v:
                pos = target
            else:
                pos = pos + hop_v if delta > 0 else pos - hop_v
            s.pos[i] = pos
            emit(e, i, ENGINE_E)
        ship_lane = int(np.rint(pos))

        # Shot: one at a time, up the ship's beam.
        flying = s.shot[i]
        if action == FIRE and not flying:
            s.shot_lane[i] = ship_lane
            s.shot_y[i] = float(SHIP_Y - 2)
            s.shot[i] = True
            emit(e, i, SHOT_E)
        old_shot_y = s.shot_y[i]
        if flying:
            s.shot_y[i] -= 3.0
            s.shot[i] = s.shot_y[i] > HORIZON_Y

        # Enemies come down, faster as they come near; past the ship they are gone, silently.
        any_alive = False
        for j in range(N_ENEMIES):
            if s.alive[i, j]:
                s.ey[i, j] = y = s.ey[i, j] + s.speed[i] * (0.6 + _ACCEL * (s.ey[i, j] - HORIZON_Y))
                s.alive[i, j] = y < BOTTOM_Y
                any_alive = True
        if any_alive:
            if s.shot[i]:
                _shoot(i, old_shot_y, e, s)
            for j in range(N_ENEMIES):
                ey = s.ey[i, j]
                if s.alive[i, j] and ey + 2 >= HIT_Y and s.lane[i, j] == ship_lane and ey <= SHIP_Y + 2:
                    e.lives[i] -= 1
                    s.alive[i] = False
                    s.shot[i] = False
                    emit(e, i, DEATH_E)
                    e.request[i] = REPAINT
                    break

        # Spawning into a free slot at the horizon when the spawn clock is due.
        s.spawn_clock[i] -= 1.0
        if s.spawn_clock[i] <= 0:
            for j in range(N_ENEMIES):
                if not s.alive[i, j]:  # the first free slot (every slot taken: the clock stays due)
                    u0, u1, u2 = rand(e, i), rand(e, i), rand(e, i)
                    s.lane[i, j] = int(u0 * N_LANES)
                    s.kind[i, j] = ROCK if u1 < s.p_rock[i] else SAUCER
                    s.ey[i, j] = float(HORIZON_Y)
                    s.alive[i, j] = True
                    # Next enemy after a uniform wait with mean 1 / (p_spawn * N_ENEMIES / 2) steps.
                    s.spawn_clock[i] = 1.0 + 4.0 * u2 / (s.p_spawn[i] * N_ENEMIES)
                    break


@njit(cache=True)
def _shoot(i, old_shot_y, e, s):  # noqa: ANN001, ANN201
    """The shot against the first enemy of its beam in the rows it crossed this step."""
    shot_y, shot_lane = s.shot_y[i], s.shot_lane[i]
    for j in range(N_ENEMIES):
        ey = s.ey[i, j]
        if s.alive[i, j] and s.lane[i, j] == shot_lane and ey + 2 >= shot_y and ey <= old_shot_y + 1:
            s.shot[i] = False
            if s.kind[i, j] == ROCK:
                emit(e, i, BLOCK_E)
                return  # a rock: the shot bounces off, no kill (so no sector end either)
            sector = s.sector[i]
            s.alive[i, j] = False
            e.score[i] += 10 * (1 + sector)
            s.kills[i] += 1
            emit(e, i, HIT_E)
            if s.kills[i] >= s.quota[i]:
                e.score[i] += 50 * (1 + sector)
                s.sector[i] = sector + 1
                s.kills[i] = 0
                s.speed[i] *= 1.1
                s.alive[i] = False
                emit(e, i, SECTOR_E)
                e.request[i] = REPAINT
            return


@njit(cache=True)
def draw(canvas, e, s):  # noqa: ANN001, ANN201
    """Static layer, then enemies on their beams (saucers, then rocks), the shot and the ship."""
    for i in range(canvas.shape[0]):
        c, pal = canvas[i], e.palettes[i]
        copy(c, s.background[i])
        for kind, spr, role in ((SAUCER, SAUCER_SPRITE, SAUCER_C), (ROCK, ROCK_SPRITE, ROCK_C)):
            for j in range(N_ENEMIES):
                if s.alive[i, j] and s.kind[i, j] == kind:
                    ey = int(s.ey[i, j])
                    blit(c, spr, ey, _ENEMY_X[s.lane[i, j], ey], pal[role])
        if s.shot[i]:
            sy = int(s.shot_y[i])
            blit(c, SHOT_SPRITE, sy, _SHOT_X[s.shot_lane[i], sy], pal[SHOT])
        blit(c, SHIP_SPRITE, SHIP_Y, int(np.rint(_SHIP_X0 + s.pos[i] * _SHIP_SPREAD)), pal[SHIP])


class LaneShooterGame(ArcadeGame):
    """Batch-native lane shooter (see the module docstring).

    Generation parameters drawn at each reset (per env): palette; every event's sound (per seed
    drawn once for the game unless ``sound_design`` says otherwise; the engine hum is a sustained low tone or square wave, 60-220 Hz, gain 0.15-0.3; the others within the
    ranges of :attr:`sounds`); hop speed 0.20-0.34 beams/step; enemy speed 0.35-0.6 px/step at the
    horizon (faster as they come near); spawn rate ``r`` 0.02-0.05 per slot and step (when an enemy
    appears, the wait for the next is drawn uniform in ``[1, 1 + 2 / (3 r)]`` steps), the first after
    1-10 steps; share of rocks 0.15-0.35; saucers per sector 8-``max_quota``; the starting beam. Enemies' beams, kinds and
    spawn times are drawn while playing from the env's own generator. The rules are
    :func:`update` and :func:`draw`.
    """

    actions = ("NOOP", "FIRE", "RIGHT", "LEFT")
    events = EVENTS
    sounds = {
        "engine": SoundRange(kinds=("tone", "square"), freq=(60.0, 220.0), gain=(0.15, 0.3), partials=(2, 5),
                             sustain=True),
        "shot": SoundRange(kinds=("chirp",), freq=(1200.0, 3000.0), sweep=(0.4, 0.7), duration=(0.015, 0.03)),
        "hit": SoundRange(kinds=("noise", "chirp"), freq=(700.0, 3000.0), sweep=(1.5, 3.0), duration=(0.03, 0.06)),
        "block": SoundRange(kinds=("tone",), freq=(2000.0, 4000.0), duration=(0.01, 0.025), partials=(1, 2)),
        "death": SoundRange(kinds=("noise",), freq=(100.0, 400.0), sweep=(2.0, 4.0), duration=(0.05, 0.064),
                            gain=(0.5, 0.8)),
        "sector": SoundRange(kinds=("tone", "square"), freq=(400.0, 1000.0), duration=(0.05, 0.064), partials=(2, 5)),
    }  # fmt: skip
    n_colors = 7
    start_lives = 3
    option_defaults: dict[str, Any] = {"max_quota": 15}

    def validate_options(self, opts: dict[str, Any]) -> None:
        """``max_quota`` (saucers per sector, upper end) must be an int in [8, 30]."""
        q = opts["max_quota"]
        if not isinstance(q, (int, np.integer)) or isinstance(q, bool) or not 8 <= q <= 30:
            raise ValueError(f"max_quota={q!r} must be an int in [8, 30]")

    state = {
        "pos": float,  # fractional beam of the ship
        "target": float,  # beam it is hopping to
        "hop_v": float,
        "shot": bool,
        "shot_lane": np.int64,
        "shot_y": float,
        "lane": (N_ENEMIES, np.int64),
        "ey": (N_ENEMIES, float),
        "kind": (N_ENEMIES, np.int64),
        "alive": (N_ENEMIES, bool),
        "speed": float,
        "p_spawn": float,
        "spawn_clock": float,
        "p_rock": float,
        "quota": np.int64,
        "kills": np.int64,
        "sector": np.int64,
        "background": ((64, 64, 3), np.uint8),
    }
    update_kernel = update
    draw_kernel = draw

    def generate(self, i: int, rng: np.random.Generator) -> None:
        """Draw env ``i``'s speeds, sector quota and starting beam."""
        self.pos[i] = self.target[i] = float(rng.integers(0, N_LANES))
        self.hop_v[i] = rng.uniform(0.20, 0.34)
        self.speed[i] = rng.uniform(0.35, 0.6)
        self.p_spawn[i] = rng.uniform(0.02, 0.05)
        self.spawn_clock[i] = rng.uniform(1.0, 10.0)
        self.p_rock[i] = rng.uniform(0.15, 0.35)
        self.quota[i] = rng.integers(8, self.opts["max_quota"] + 1)
        self.kills[i] = 0
        self.sector[i] = 0
        self.shot[i] = False
        self.alive[i] = False
        self._paint_background(i)

    def _paint_background(self, i: int) -> None:
        """Static layer of env ``i``: space, the dotted beams, lives and sector marks."""
        pal = self.palettes[i]
        bg = self.background[i]
        bg[:] = pal[SPACE]
        rows = np.arange(HORIZON_Y, BOTTOM_Y + 1, 2)
        for lane in range(N_LANES):
            bg[rows, np.round(lane_x(lane, rows)).astype(np.intp)] = pal[BEAM]
        bg[HORIZON_Y, 8:57] = pal[BEAM]
        for life in range(min(int(self.lives[i]), 5)):
            bg[1, 1 + 3 * life : 3 + 3 * life] = pal[HUD]
        for s in range(min(int(self.sector[i]), 10)):
            bg[1, 62 - 2 * s] = pal[SHIP]

    def on_request(self, i: int, code: int, rng: np.random.Generator) -> None:
        """Lives or sector changed: repaint env ``i``'s static layer."""
        self._paint_background(i)


_DOC_TABLES = """
    ## Observation Space

    | Key | Shape | Dtype | Description |
    |-----|-------|-------|-------------|
    | `image` | `(image_size, image_size, 3)` (default `(64, 64, 3)`) | uint8 | the 64 x 64 canvas, nearest-neighbour resized |
    | `audio` | `(1024,)`, or `(K, 1024)` with `audio_history=K` | float32 in [-1, 1] | 64 ms at 16 kHz: the engine hum in every step the ship moves, plus this step's event sounds; silence when neither |

    ## Action Space

    `Discrete(4)`:

    | Action | Meaning |
    |--------|---------|
    | 0 | NOOP |
    | 1 | FIRE (one shot at a time, up the ship's beam) |
    | 2 | RIGHT (hop one beam right, from rest) |
    | 3 | LEFT (hop one beam left, from rest) |

    ## Rewards

    | Event | Reward |
    |-------|--------|
    | saucer destroyed | 10 x sector number (from 1) |
    | sector cleared | 50 x sector number |
    | anything else | 0 |

    The reward is the change of `info["score"]`. An episode ends (`terminated`) when the 3 lives
    are lost, or is truncated after 4,000 steps. `info["events"]` lists this step's events among
    `engine` (the ship moved: the sustained hum), `shot`, `hit`, `block` (a shot bounced off a
    rock), `death` and `sector`; each has its own sound.
"""


class LaneShooterEnv(ArcadeEnv):
    """``SEMI/LaneShooter-AV-v0``: Beam-Rider-like, with a constant engine hum whenever the ship moves."""

    __doc__ = (__doc__ or "") + _DOC_TABLES
    game_class = LaneShooterGame


class LaneShooterVectorEnv(ArcadeVectorEnv):
    """Batched ``SEMI/LaneShooter-AV-v0`` (``gymnasium.make_vec``'s vector entry point)."""

    __doc__ = (__doc__ or "") + _DOC_TABLES
    game_class = LaneShooterGame
