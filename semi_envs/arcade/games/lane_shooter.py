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
    ['engine']
"""

from __future__ import annotations

from typing import Any

import numpy as np

from semi_envs.arcade.audio import SoundRange
from semi_envs.arcade.engine import ArcadeEnv, ArcadeGame, ArcadeVectorEnv
from semi_envs.arcade.games._stamp import RGB, Stamp, void_palette
from semi_envs.arcade.raster import sprite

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

SHIP_SPRITE = Stamp(sprite("..#..", ".###.", "##.##"))
SAUCER_SPRITE = Stamp(sprite(".###.", "#####", ".#.#."))
ROCK_SPRITE = Stamp(sprite(".##.", "####", ".##."))
SHOT_SPRITE = Stamp(sprite("#", "#"))


def lane_x(lane: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
    """Column of the centre of (fractional) beam ``lane`` at row ``y``: the beams converge upwards."""
    depth = (np.asarray(y, np.float64) - HORIZON_Y) / (BOTTOM_Y - HORIZON_Y)
    return 32.0 + (np.asarray(lane, np.float64) - 2.0) * (2.5 + 9.5 * np.clip(depth, 0.0, 1.0))


_SHIP_DX = lane_x(np.arange(N_LANES), SHIP_Y + 1)


class LaneShooterGame(ArcadeGame):
    """Batch-native lane shooter (see the module docstring).

    Generation parameters drawn at each reset (per env): palette; every event's sound (per seed
    drawn once for the game unless ``sound_design`` says otherwise; the engine hum is a sustained low tone or square wave, 60-220 Hz, gain 0.15-0.3; the others within the
    ranges of :attr:`sounds`); hop speed 0.20-0.34 beams/step; enemy speed 0.35-0.6 px/step at the
    horizon (faster as they come near); spawn rate ``r`` 0.02-0.05 per slot and step (when an enemy
    appears, the wait for the next is drawn uniform in ``[1, 1 + 2 / (3 r)]`` steps), the first after
    1-10 steps; share of rocks 0.15-0.35; saucers per sector 8-``max_quota``; the starting beam. Enemies' beams, kinds and
    spawn times are drawn while playing from the env's own generator.

    The single env runs scalar twins (:meth:`update_one`, :meth:`draw_one`: the same rules in plain
    Python over element 0 of the state arrays, several times faster at ``B = 1``); the vector env
    runs the batched :meth:`update` and :meth:`draw`.
    """

    actions = ("NOOP", "FIRE", "RIGHT", "LEFT")
    events = ("engine", "shot", "hit", "block", "death", "sector")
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

    def make_views(self) -> None:
        """The palettes as 3-byte colours (a view: re-made after unpickling)."""
        self._vpal = void_palette(self.palettes)

    def allocate(self) -> None:
        """State arrays: ship, shot, enemies, sector."""
        self.pos = self.zeros()  # fractional beam of the ship
        self.target = self.zeros()  # beam it is hopping to
        self.hop_v = self.zeros()
        self.shot = self.zeros(dtype=bool)
        self.shot_lane = self.zeros(dtype=np.int64)
        self.shot_y = self.zeros()
        self.lane = self.zeros(N_ENEMIES, dtype=np.int64)
        self.ey = self.zeros(N_ENEMIES)
        self.kind = self.zeros(N_ENEMIES, dtype=np.int64)
        self.alive = self.zeros(N_ENEMIES, dtype=bool)
        self.speed = self.zeros()
        self.p_spawn = self.zeros()
        self.spawn_clock = self.zeros()
        self.p_rock = self.zeros()
        self.quota = self.zeros(dtype=np.int64)
        self.kills = self.zeros(dtype=np.int64)
        self.sector = self.zeros(dtype=np.int64)
        self.background = self.zeros(*self.canvas_shape, 3, dtype=np.uint8)
        self._ship_y = np.full((self.num_envs, 1), SHIP_Y)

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

    def update(self, actions: np.ndarray) -> None:
        """Hop between beams (hum), fire, move enemies, resolve hits; sector end at the quota."""
        # Rare branches are guarded with np.count_nonzero: at B = 1 numpy call overhead is the cost.
        # Hopping: a new hop only from rest; the hum sounds in every step the ship moves.
        at_rest = self.pos == self.target
        self.target = np.where(at_rest, _HOP_TO[self.target.astype(np.intp), actions], self.target)
        delta = self.target - self.pos
        moving = delta != 0
        if np.count_nonzero(moving):
            self.pos = np.where(
                np.abs(delta) <= self.hop_v, self.target, self.pos + np.sign(delta) * self.hop_v
            )
            self.emit("engine", moving)
        ship_lane = np.rint(self.pos).astype(np.int64)

        # Shot: one at a time, up the ship's beam.
        flying = self.shot.copy()
        fire = np.greater(actions == FIRE, flying)  # asked to fire and no shot flying
        if np.count_nonzero(fire):
            self.shot_lane = np.where(fire, ship_lane, self.shot_lane)
            self.shot_y = np.where(fire, float(SHIP_Y - 2), self.shot_y)
            self.shot |= fire
            self.emit("shot", fire)
        old_shot_y = self.shot_y
        if np.count_nonzero(flying):
            self.shot_y = self.shot_y - 3.0 * flying
            self.shot &= self.shot_y > HORIZON_Y

        # Enemies come down, faster as they come near; past the ship they are gone, silently.
        if np.count_nonzero(self.alive):
            self.ey += self.alive * self.speed[:, None] * (0.6 + _ACCEL * (self.ey - HORIZON_Y))
            self.alive &= self.ey < BOTTOM_Y
            if np.count_nonzero(self.shot):
                self._shoot(old_shot_y)
            near = self.alive & (self.ey + 2 >= HIT_Y)  # usually nobody: one cheap test first
            crash = None
            if np.count_nonzero(near):
                crash = (near & (self.lane == ship_lane[:, None]) & (self.ey <= SHIP_Y + 2)).any(
                    axis=1
                )
            if crash is not None and np.count_nonzero(crash):
                self.lives -= crash
                self.alive &= ~crash[:, None]
                self.shot &= ~crash
                self.emit("death", crash)
                for i in np.nonzero(crash)[0]:
                    self._paint_background(i)

        # Spawning into a free slot at the horizon when the env's spawn clock is due.
        self.spawn_clock -= 1.0
        due = self.spawn_clock <= 0
        if np.count_nonzero(due):
            self._spawn(due)

    def _spawn(self, due: np.ndarray) -> None:
        """One enemy (beam, kind drawn now) comes over the horizon in the ``due`` envs with a free slot."""
        free = ~self.alive
        spawn_env = due & free.any(axis=1)
        if not np.count_nonzero(spawn_env):
            return  # every slot taken: the clock stays due
        u = self.rand(3, mask=spawn_env)
        envs = np.nonzero(spawn_env)[0]
        j = np.argmax(free, axis=1)[envs]
        self.lane[envs, j] = (u[envs, 0] * N_LANES).astype(np.int64)
        self.kind[envs, j] = (u[envs, 1] < self.p_rock[envs]).astype(np.int64)
        self.ey[envs, j] = float(HORIZON_Y)
        self.alive[envs, j] = True
        # Next enemy after a uniform wait with mean 1 / (p_spawn * N_ENEMIES / 2) steps.
        self.spawn_clock = np.where(
            spawn_env, 1.0 + 4.0 * u[:, 2] / (self.p_spawn * N_ENEMIES), self.spawn_clock
        )

    def _shoot(self, old_shot_y: np.ndarray) -> None:
        """The shot against the enemies of its beam (swept over the rows it crossed this step)."""
        in_beam = self.alive & (
            self.lane == self.shot_lane[:, None]
        )  # usually few: test them first
        if not np.count_nonzero(in_beam):
            return
        hit = (
            in_beam & self.shot[:, None]
            & (self.ey + 2 >= self.shot_y[:, None]) & (self.ey <= old_shot_y[:, None] + 1)
        )  # fmt: skip
        if not np.count_nonzero(hit):
            return
        hit_env = hit.any(axis=1)
        first = np.argmax(hit, axis=1)
        first_kind = self.kind[np.arange(self.num_envs), first]
        destroyed = hit_env & (first_kind == SAUCER)
        blocked = hit_env & (first_kind == ROCK)
        self.alive[destroyed, first[destroyed]] = False
        self.shot &= ~hit_env
        self.score += destroyed * 10 * (1 + self.sector)
        self.kills += destroyed
        self.emit("hit", destroyed)
        self.emit("block", blocked)
        done_sector = self.kills >= self.quota
        if np.count_nonzero(done_sector):
            self.score += done_sector * 50 * (1 + self.sector)
            self.sector += done_sector
            self.kills = np.where(done_sector, 0, self.kills)
            self.speed = np.where(done_sector, self.speed * 1.1, self.speed)
            self.alive &= ~done_sector[:, None]
            self.emit("sector", done_sector)
            for i in np.nonzero(done_sector)[0]:
                self._paint_background(i)

    def draw(self, canvas: np.ndarray) -> None:
        """Static layer, then enemies on their beams, the shot and the ship."""
        canvas[:] = self.background
        pal = self._vpal  # 3-byte colours
        if np.count_nonzero(self.alive):
            # Dead enemies keep the row they fell past the bottom at: far down after many sectors'
            # speed-ups, so clip it into the tables (only the alive ones are drawn).
            ey = np.minimum(self.ey, BOTTOM_Y).astype(np.intp)
            ex = _ENEMY_X[self.lane, ey]
            saucers = self.alive & (self.kind == SAUCER)
            SAUCER_SPRITE(canvas, ey, ex, pal[:, SAUCER_C], alive=saucers, inside=True)
            rocks = np.greater(self.alive, saucers)  # alive and not a saucer: a rock
            if np.count_nonzero(rocks):
                ROCK_SPRITE(canvas, ey, ex, pal[:, ROCK_C], alive=rocks, inside=True)
        if np.count_nonzero(self.shot):
            sy = self.shot_y.astype(np.intp)
            SHOT_SPRITE(
                canvas,
                sy[:, None],
                _SHOT_X[self.shot_lane, sy][:, None],
                pal[:, SHOT],
                alive=self.shot[:, None],
                inside=True,
            )
        ship_x = np.rint(_SHIP_X0 + self.pos * _SHIP_SPREAD)
        SHIP_SPRITE(canvas, self._ship_y, ship_x[:, None], pal[:, SHIP], inside=True)

    # ------------------------------------------------------------------ scalar twins (single env)
    def update_one(self, action: int) -> None:
        """Scalar twin of :meth:`update` for the single game: the same rules, in the same order.

        Python floats do float64 arithmetic bit for bit, so every state array ends up exactly as
        :meth:`update` leaves it (``tests/test_arcade_twins.py`` checks this step by step).
        """
        # Hopping: a new hop only from rest; the hum sounds in every step the ship moves.
        pos = self.pos.item()
        target = self.target.item()
        if pos == target:
            target = _HOP_TO_LIST[int(target)][action]
            self.target[0] = target
        delta = target - pos
        if delta != 0:
            hop_v = self.hop_v.item()
            if abs(delta) <= hop_v:
                pos = target
            else:
                pos = pos + hop_v if delta > 0 else pos - hop_v  # pos + sign(delta) * hop_v
            self.pos[0] = pos
            self.emit_one("engine")
        ship_lane = round(pos)  # half to even, like np.rint

        # Shot: one at a time, up the ship's beam.
        flying = self.shot.item()
        shot = flying
        shot_y = self.shot_y.item()
        if action == FIRE and not flying:
            self.shot_lane[0] = ship_lane
            shot_y = float(SHIP_Y - 2)
            shot = True
            self.emit_one("shot")
        old_shot_y = shot_y
        if flying:
            shot_y -= 3.0
            shot = shot_y > HORIZON_Y
        self.shot_y[0] = shot_y
        self.shot[0] = shot

        # Enemies come down, faster as they come near; past the ship they are gone, silently.
        alive = self.alive[0].tolist()
        if True in alive:
            ey = self.ey[0].tolist()
            speed = self.speed.item()
            for j in range(N_ENEMIES):
                if alive[j]:
                    ey[j] = y = ey[j] + speed * (0.6 + _ACCEL * (ey[j] - HORIZON_Y))
                    alive[j] = y < BOTTOM_Y
            self.ey[0] = ey
            self.alive[0] = alive
            lane = self.lane[0].tolist()
            if shot:
                self._shoot_one(alive, ey, lane, shot_y, old_shot_y)
                alive = self.alive[0].tolist()
            for j in range(N_ENEMIES):
                if alive[j] and ey[j] + 2 >= HIT_Y and lane[j] == ship_lane and ey[j] <= SHIP_Y + 2:
                    self.lives[0] -= 1
                    self.alive[0] = alive = [False] * N_ENEMIES
                    self.shot[0] = False
                    self.emit_one("death")
                    self._paint_background(0)
                    break

        # Spawning into a free slot at the horizon when the spawn clock is due.
        spawn_clock = self.spawn_clock.item() - 1.0
        if spawn_clock <= 0 and False in alive:  # every slot taken: the clock stays due
            u0, u1, u2 = self.rand_one(3)
            j = alive.index(False)
            self.lane[0, j] = int(u0 * N_LANES)
            self.kind[0, j] = int(u1 < self.p_rock.item())
            self.ey[0, j] = float(HORIZON_Y)
            self.alive[0, j] = True
            spawn_clock = 1.0 + 4.0 * u2 / (self.p_spawn.item() * N_ENEMIES)
        self.spawn_clock[0] = spawn_clock

    def _shoot_one(
        self, alive: list[bool], ey: list[float], lane: list[int], shot_y: float, old_shot_y: float
    ) -> None:
        """Scalar twin of :meth:`_shoot`: the first enemy in the shot's beam and swept rows."""
        shot_lane = self.shot_lane.item()
        for j in range(N_ENEMIES):
            in_rows = ey[j] + 2 >= shot_y and ey[j] <= old_shot_y + 1
            if alive[j] and lane[j] == shot_lane and in_rows:
                break
        else:
            return
        self.shot[0] = False
        sector = self.sector.item()
        if self.kind[0, j] == ROCK:
            self.emit_one("block")
            return  # a rock: the shot bounces off, no kill (so no sector end either)
        self.alive[0, j] = False
        self.score[0] += 10 * (1 + sector)
        kills = self.kills.item() + 1
        self.kills[0] = kills
        self.emit_one("hit")
        if kills >= self.quota.item():
            self.score[0] += 50 * (1 + sector)
            self.sector[0] = sector + 1
            self.kills[0] = 0
            self.speed[0] = self.speed.item() * 1.1
            self.alive[0] = False
            self.emit_one("sector")
            self._paint_background(0)

    def draw_one(self, canvas: np.ndarray) -> None:
        """Scalar twin of :meth:`draw`: one ``put`` of precomputed pixel indices per sprite."""
        canvas[:] = self.background
        pixels = canvas.view(RGB)  # one 3-byte element per pixel; put() takes flat indices
        packed = self.packed[0]
        alive = self.alive[0].tolist()
        if True in alive:
            ey = self.ey[0].tolist()
            lane = self.lane[0].tolist()
            kind = self.kind[0].tolist()
            rocks = []
            color = packed[SAUCER_C]
            for j in range(N_ENEMIES):  # saucers first, then rocks over them, as draw() does
                if alive[j]:
                    if kind[j] == SAUCER:
                        pixels.put(_SAUCER_PIX[lane[j]][int(ey[j])], color)
                    else:
                        rocks.append(j)
            if rocks:
                color = packed[ROCK_C]
                for j in rocks:
                    pixels.put(_ROCK_PIX[lane[j]][int(ey[j])], color)
        if self.shot.item():
            pixels.put(_SHOT_PIX[self.shot_lane.item()][int(self.shot_y.item())], packed[SHOT])
        pixels.put(_SHIP_PIX[round(_SHIP_X0 + self.pos.item() * _SHIP_SPREAD)], packed[SHIP])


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


def _pixel_table(stamp: Stamp, tops: np.ndarray) -> list:
    """Nested lists shaped like ``tops``: the flat pixel indices of ``stamp`` at each top-left pixel."""
    offsets = stamp.dy * _W + stamp.dx
    return [_pixel_table(stamp, t) for t in tops] if tops.ndim else offsets + int(tops)


_W = LaneShooterGame.canvas_shape[1]
_HOP_TO_LIST = _HOP_TO.tolist()  # (beam, action) -> beam, as Python floats
# Flat pixel indices of each sprite where draw() stamps it (scalar twin): [lane][row] or [column].
_SAUCER_PIX = _pixel_table(SAUCER_SPRITE, _ROWS[None, :] * _W + _ENEMY_X)
_ROCK_PIX = _pixel_table(ROCK_SPRITE, _ROWS[None, :] * _W + _ENEMY_X)
_SHOT_PIX = _pixel_table(SHOT_SPRITE, _ROWS[None, :] * _W + _SHOT_X)
_SHIP_PIX = _pixel_table(SHIP_SPRITE, SHIP_Y * _W + np.arange(_W - 4))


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
