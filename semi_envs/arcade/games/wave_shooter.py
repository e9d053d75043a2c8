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
    ['shot']
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from semi_envs.arcade.audio import SoundRange
from semi_envs.arcade.engine import ArcadeEnv, ArcadeGame, ArcadeVectorEnv
from semi_envs.arcade.games._stamp import RGB, Stamp, void_palette
from semi_envs.arcade.raster import Sprite, sprite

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
X_MIN_F, X_MAX_F, BAND_BOTTOM_F = float(X_MIN), float(X_MAX), float(BAND_BOTTOM)  # the same, for the scalar twin
# Palette roles.
SKY, GROUND, BUILDING, PLAYER, SHOT, ENEMY, BOMB, HUD = range(8)

# Sprite shapes (raster.Sprite: the scalar twin draws them through the pixel tables below) and
# their stampers (the batched draw).
CANNON_SHAPE = sprite("..#..", ".###.", "#####")
RAIDER_SHAPES = (
    sprite("#.#.#", "#####", ".#.#."),
    sprite(".###.", "#####", "#...#"),
    sprite("##.##", ".###.", "..#.."),
)
BOMB_SHAPE = sprite("#", "#")
SHOT_SHAPE = sprite("#", "#", "#")
CANNON = Stamp(CANNON_SHAPE)
RAIDERS = tuple(Stamp(shape) for shape in RAIDER_SHAPES)
BOMB_SPRITE = Stamp(BOMB_SHAPE)
SHOT_SPRITE = Stamp(SHOT_SHAPE)

_MOVE = np.array([0.0, 0.0, 1.0, -1.0, 1.0, -1.0])
_FIRES = np.array([False, True, False, False, True, True])
_MOVE_ONE = tuple(_MOVE.tolist())  # the same tables as Python scalars (the scalar twin)
_FIRES_ONE = tuple(_FIRES.tolist())
_SLOTS = range(N_ENEMIES)
H = W = 64  # canvas rows and columns (the default canvas_shape the layout is drawn for)


def _pixel_table(shape: Sprite) -> np.ndarray:
    """``(H * W, pixels)`` flat canvas indices of ``shape``'s pixels for each top-left position."""
    return np.arange(H * W, dtype=np.intp)[:, None] + shape.offsets(W)


# The scalar twin's sprite pixels: one table row per top-left corner y * W + x (about 1.4 MB in
# all), so drawing a sprite is a row lookup instead of an add of offsets.
_PIXELS = {shape: _pixel_table(shape) for shape in (CANNON_SHAPE, *RAIDER_SHAPES, BOMB_SHAPE, SHOT_SHAPE)}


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
    drop per bounce of 1-3 px; every wave is 10% faster than the one before.

    The single env runs scalar twins (:meth:`update_one`, :meth:`draw_one`: the same rules on
    Python scalars, checked step by step against :meth:`update` and :meth:`draw` by
    ``tests/test_arcade_twins.py``); the vector env runs the batched hooks.
    """

    actions = ("NOOP", "FIRE", "RIGHT", "LEFT", "RIGHTFIRE", "LEFTFIRE")
    events = ("shot", "hit", "bomb", "damage", "destroyed", "death", "wave")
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

    def make_views(self) -> None:
        """The palettes as 3-byte colours (a view: re-made after unpickling)."""
        self._vpal = void_palette(self.palettes)

    def allocate(self) -> None:
        """State arrays: raiders, their bombs, cannon, shot, buildings, wave parameters."""
        self.ex, self.ey = self.zeros(N_ENEMIES), self.zeros(N_ENEMIES)
        self.alive = self.zeros(N_ENEMIES, dtype=bool)
        self.vx = self.zeros()  # the wave's horizontal speed (signed)
        self.drop = self.zeros()  # px down per bounce
        self.kind = self.zeros(dtype=np.int64)  # raider shape of the wave
        self.bx, self.by = self.zeros(N_ENEMIES), self.zeros(N_ENEMIES)
        self.bomb = self.zeros(N_ENEMIES, dtype=bool)
        self.px = self.zeros()
        self.sx, self.sy = self.zeros(), self.zeros()
        self.shot = self.zeros(dtype=bool)
        self.bld_x0 = self.zeros(MAX_BUILDINGS, dtype=np.int64)
        self.bld_x1 = self.zeros(MAX_BUILDINGS, dtype=np.int64)  # == x0 for absent buildings
        self.hp = self.zeros(MAX_BUILDINGS, dtype=np.int64)
        self.speed = self.zeros()
        self.p_bomb = self.zeros()
        self.bomb_clock = self.zeros()
        self.bomb_v = self.zeros()
        self.player_v = self.zeros()
        self.wave = self.zeros(dtype=np.int64)
        self.background = self.zeros(*self.canvas_shape, 3, dtype=np.uint8)
        self._envs = np.arange(self.num_envs)
        self._slots = np.arange(N_ENEMIES)
        self._player_y = np.full((self.num_envs, 1), PLAYER_Y)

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
        u = np.zeros((self.num_envs, 4 + N_ENEMIES))
        u[i] = rng.random(4 + N_ENEMIES)
        self._spawn_wave(self._envs == i, u)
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

    def _spawn_wave(self, mask: np.ndarray, u: np.ndarray) -> None:
        """New wave in the envs of ``mask`` from uniforms ``u`` ``(B, 4 + N_ENEMIES)``."""
        n = 3 + np.minimum((u[:, 0] * (N_ENEMIES - 2)).astype(np.int64), N_ENEMIES - 3)
        self.kind = np.where(
            mask, np.minimum((u[:, 1] * len(RAIDERS)).astype(np.int64), 2), self.kind
        )
        direction = np.where(u[:, 2] < 0.5, -1.0, 1.0)
        self.vx = np.where(mask, direction * self.speed * 1.1 ** np.minimum(self.wave, 10), self.vx)
        self.drop = np.where(mask, 1.0 + 2.0 * u[:, 3], self.drop)
        slots = self._slots[None, :]
        spacing = 52.0 / n[:, None]
        x = X_MIN + 1 + spacing * slots + u[:, 4:] * np.maximum(spacing - 6.0, 0.0)
        order = np.argsort(u[:, 4:], axis=1)  # entry order: who comes down first
        y = -4.0 - 5.0 * np.argsort(order, axis=1)
        m = mask[:, None]
        self.ex = np.where(m, np.clip(x, X_MIN, X_MAX), self.ex)
        self.ey = np.where(m, y, self.ey)
        self.alive = np.where(m, slots < n[:, None], self.alive)

    def update(self, actions: np.ndarray) -> None:
        """Move cannon, shot, raiders and bombs; resolve hits; next wave when one is cleared."""
        # Rare branches are guarded with np.count_nonzero: at B = 1 numpy call overhead is the cost.
        # Cannon and shot.
        self.px = np.minimum(np.maximum(self.px + _MOVE[actions] * self.player_v, X_MIN), X_MAX)
        flying = self.shot.copy()
        fire = _FIRES[actions] & ~flying
        if np.count_nonzero(fire):
            self.sx = np.where(fire, self.px + 2, self.sx)
            self.sy = np.where(fire, PLAYER_Y - 3, self.sy)
            self.shot |= fire
            self.emit("shot", fire)
        old_sy = self.sy
        if np.count_nonzero(flying):
            self.sy = self.sy - 4.0 * flying
            self.shot &= self.sy >= 0

        # Raiders: come down into the band, drift, drop at each bounce.
        alive = self.alive
        entering = self.ey < BAND_TOP
        coming = entering & alive
        if np.count_nonzero(coming):
            self.ey = self.ey + 1.5 * coming
        nx = self.ex + self.vx[:, None]
        bounce = ((nx < X_MIN) | (nx > X_MAX)) & alive
        self.ex = np.minimum(np.maximum(nx, X_MIN), X_MAX)
        if np.count_nonzero(bounce):
            any_bounce = bounce.any(axis=1)
            self.vx = np.where(any_bounce, -self.vx, self.vx)
            drop = any_bounce[:, None] & ~entering
            self.ey = np.where(drop, np.minimum(self.ey + self.drop[:, None], BAND_BOTTOM), self.ey)

        # Shot against raiders (swept over the rows the shot crossed this step).
        if np.count_nonzero(self.shot):
            column = np.floor(self.sx)[:, None] - np.floor(
                self.ex
            )  # the shot's column in each raider
            under = (
                (column >= 0) & (column <= 4) & alive & self.shot[:, None]
            )  # usually few: test first
            hit_any = under
            if np.count_nonzero(under):
                hit_any = (
                    under & (self.ey + 2 >= self.sy[:, None]) & (self.ey <= old_sy[:, None] + 2)
                )
            if np.count_nonzero(hit_any):
                hit_env = hit_any.any(axis=1)
                first = np.argmax(hit_any, axis=1)
                self.alive[hit_env, first[hit_env]] = False
                self.shot &= ~hit_env
                self.score += hit_env * 10 * (1 + self.kind)
                self.emit("hit", hit_env)

        # Bombs: dropped by settled raiders with a free bomb slot.
        # A per-env clock says when the next bomb falls (random numbers are drawn only then).
        falling = self.bomb.copy()
        self.bomb_clock -= 1.0
        ready = self.bomb_clock <= 0
        if np.count_nonzero(ready):
            self._drop_bombs(ready, entering)
        death = damaged = None
        if np.count_nonzero(falling):
            self.by = self.by + self.bomb_v[:, None] * falling
            # Bomb against the cannon.
            pxi = np.floor(self.px)[:, None]
            on_player = (
                self.bomb & (self.by + 1 >= PLAYER_Y) & (self.by <= PLAYER_Y + 2)
                & (self.bx >= pxi) & (self.bx <= pxi + 4)
            )  # fmt: skip
            if np.count_nonzero(on_player):
                death = on_player.any(axis=1)
                self.lives -= death
                self.bomb &= ~death[:, None]  # a destroyed cannon clears the sky of bombs
                self.emit("death", death)
            # Bombs reaching the buildings or the ground.
            landed = self.bomb & (self.by + 1 >= GROUND_Y)
            if np.count_nonzero(landed):
                damaged = self._land(landed)
        if death is not None or damaged is not None:
            changed = (death if death is not None else False) | (
                damaged if damaged is not None else False
            )
            for i in np.nonzero(changed)[0]:  # rare: a life lost or a building hit
                self._paint_background(i)

        # Wave cleared: a bonus per standing storey, then the next wave.
        # Some env can have no raider left only if the total is at most (B - 1) * N_ENEMIES.
        if np.count_nonzero(self.alive) <= (self.num_envs - 1) * N_ENEMIES:
            cleared = ~self.alive.any(axis=1) & ~self.terminated
            if np.count_nonzero(cleared):
                self.score += cleared * 5 * self.hp.sum(axis=1)
                self.wave += cleared
                self._spawn_wave(cleared, self.rand(4 + N_ENEMIES, mask=cleared))
                self.emit("wave", cleared)

    def update_one(self, action: int) -> None:
        """Scalar twin of :meth:`update` for the single game: the same rules, in the same order.

        Plain Python over element 0 of the state arrays (a list per row of raider or bomb slots),
        with the same random draws; a new wave (rare) goes through the batched :meth:`_spawn_wave`.
        """
        # Cannon and shot.
        px = self.px.item() + _MOVE_ONE[action] * self.player_v.item()
        px = X_MIN_F if px < X_MIN else (X_MAX_F if px > X_MAX else px)
        self.px[0] = px
        flying = self.shot.item()
        shot = flying
        sx, sy = self.sx.item(), self.sy.item()
        if _FIRES_ONE[action] and not flying:
            sx = px + 2
            sy = float(PLAYER_Y - 3)
            shot = True
            self.sx[0] = sx
            self.emit_one("shot")
        old_sy = sy
        if flying:
            sy = sy - 4.0
            shot = sy >= 0
        self.sy[0] = sy

        # Raiders: come down into the band, drift, drop at each bounce.
        alive = self.alive.tolist()[0]
        ex, ey = self.ex.tolist()[0], self.ey.tolist()[0]
        entering = [y < BAND_TOP for y in ey]
        ey = [y + 1.5 if e and a else y for y, e, a in zip(ey, entering, alive, strict=True)]
        vx = self.vx.item()
        nx = [x + vx for x in ex]
        bounce = any([a and (x < X_MIN or x > X_MAX) for x, a in zip(nx, alive, strict=True)])
        ex = [X_MIN_F if x < X_MIN else (X_MAX_F if x > X_MAX else x) for x in nx]
        if bounce:
            self.vx[0] = -vx
            drop = self.drop.item()
            ey = [y if e else min(y + drop, BAND_BOTTOM_F) for y, e in zip(ey, entering, strict=True)]

        # Shot against raiders (swept over the rows the shot crossed this step): the first slot hit.
        if shot:
            column = math.floor(sx)
            for j in _SLOTS:
                if (
                    alive[j]
                    and 0 <= column - math.floor(ex[j]) <= 4
                    and ey[j] + 2 >= sy
                    and ey[j] <= old_sy + 2
                ):
                    alive[j] = False
                    self.alive[0, j] = False
                    shot = False
                    self.score[0] += 10 * (1 + self.kind.item())
                    self.emit_one("hit")
                    break
        self.shot[0] = shot
        self.ex[0] = ex
        self.ey[0] = ey

        # Bombs: dropped by settled raiders with a free bomb slot, when the clock is due.
        bomb = self.bomb.tolist()[0]
        falling = bomb[:]  # the bombs already in the air (one dropped now moves from the next step)
        clock = self.bomb_clock.item() - 1.0
        self.bomb_clock[0] = clock
        if clock <= 0:
            self._drop_bomb_one(bomb, alive, entering, ex, ey)
        death = damaged = False
        if any(falling):
            bomb_v = self.bomb_v.item()
            by = [y + bomb_v if f else y for y, f in zip(self.by.tolist()[0], falling, strict=True)]
            self.by[0] = by
            bx = self.bx.tolist()[0]
            # Bomb against the cannon.
            pxi = math.floor(px)
            if any(
                [
                    b and y + 1 >= PLAYER_Y and y <= PLAYER_Y + 2 and pxi <= x <= pxi + 4
                    for b, y, x in zip(bomb, by, bx, strict=True)
                ]
            ):
                death = True
                self.lives[0] -= 1
                bomb = [False] * N_ENEMIES  # a destroyed cannon clears the sky of bombs
                self.bomb[0] = False
                self.emit_one("death")
            # Bombs reaching the buildings or the ground.
            landed = [b and y + 1 >= GROUND_Y for b, y in zip(bomb, by, strict=True)]
            if any(landed):
                damaged = self._land_one(landed, bx)
        if death or damaged:
            self._paint_background(0)  # rare: a life lost or a building hit

        # Wave cleared (and the game not over): a bonus per standing storey, then the next wave.
        if not any(alive) and not self.terminated.item():
            self.score[0] += 5 * sum(self.hp.tolist()[0])
            self.wave[0] += 1
            self._spawn_wave(np.ones(1, bool), self.rand(4 + N_ENEMIES))
            self.emit_one("wave")

    def _drop_bomb_one(
        self, bomb: list[bool], alive: list[bool], entering: list[bool], ex: list[float], ey: list[float]
    ) -> None:
        """Scalar twin of :meth:`_drop_bombs`: one settled raider with a free slot drops a bomb.

        ``bomb`` (the slots' bomb flags) is updated in place, as is the state.
        """
        eligible = [j for j in _SLOTS if alive[j] and not bomb[j] and not entering[j]]
        n = len(eligible)
        if not n:
            return  # nobody can drop yet: the clock stays due
        u0, u1 = self.rand_one(2)
        j = eligible[min(int(u0 * n), n - 1)]
        bomb[j] = True
        self.bomb[0, j] = True
        self.bx[0, j] = math.floor(ex[j]) + 2
        self.by[0, j] = ey[j] + 3
        # Next drop after a uniform wait with mean 1 / (p_bomb * raiders able to drop).
        mean = 1.0 / (self.p_bomb.item() * n)
        self.bomb_clock[0] = 1.0 + 2.0 * mean * u1
        self.emit_one("bomb")

    def _land_one(self, landed: list[bool], bx: list[float]) -> bool:
        """Scalar twin of :meth:`_land`: bombs ``landed`` hit the buildings under them; return whether any was."""
        hp = self.hp.tolist()[0]
        x0, x1 = self.bld_x0.tolist()[0], self.bld_x1.tolist()[0]
        standing = sum(hp)
        damaged = False
        fallen = 0
        for k in range(MAX_BUILDINGS):
            if hp[k] > 0:
                damage = sum(1 for j in _SLOTS if landed[j] and x0[k] <= bx[j] < x1[k])
                if damage:
                    damaged = True
                    hp[k] = max(hp[k] - damage, 0)
                    fallen += hp[k] == 0
        if damaged:
            self.hp[0] = hp
            self.emit_one("damage")
        if fallen:
            self.emit_one("destroyed", fallen)
        self.bomb[0] = [b and not down for b, down in zip(self.bomb.tolist()[0], landed, strict=True)]
        if sum(hp) == 0 and standing > 0:
            self.terminated[0] = True
        return damaged

    def _drop_bombs(self, ready: np.ndarray, entering: np.ndarray) -> None:
        """In the ``ready`` envs one settled raider with a free bomb slot drops a bomb."""
        eligible = self.alive & ~self.bomb & ~entering & ready[:, None]
        n = eligible.sum(axis=1)
        dropping = n > 0
        if not np.count_nonzero(dropping):
            return  # nobody can drop yet: the clock stays due
        u = self.rand(2, mask=dropping)
        which = np.minimum((u[:, 0] * n).astype(np.int64), np.maximum(n - 1, 0))
        j = np.argmax(np.cumsum(eligible, axis=1) > which[:, None], axis=1)
        envs = np.nonzero(dropping)[0]
        j = j[envs]
        self.bomb[envs, j] = True
        self.bx[envs, j] = np.floor(self.ex[envs, j]) + 2
        self.by[envs, j] = self.ey[envs, j] + 3
        # Next drop after a uniform wait with mean 1 / (p_bomb * raiders able to drop).
        mean = 1.0 / (self.p_bomb * np.maximum(n, 1))
        self.bomb_clock = np.where(dropping, 1.0 + 2.0 * mean * u[:, 1], self.bomb_clock)
        self.emit("bomb", dropping)

    def _land(self, landed: np.ndarray) -> np.ndarray:
        """Bombs ``landed`` ``(B, N)`` hit the buildings under them (or the ground); return damaged envs."""
        bx = self.bx[:, :, None]
        over = (
            landed[:, :, None] & (bx >= self.bld_x0[:, None, :]) & (bx < self.bld_x1[:, None, :])
            & (self.hp[:, None, :] > 0)
        )  # fmt: skip
        damage = over.sum(axis=1)  # (B, buildings)
        before = self.hp
        self.hp = np.maximum(self.hp - damage, 0)
        fallen = (before > 0) & (self.hp == 0)
        damaged = (damage > 0).any(axis=1)
        self.emit("damage", damaged)
        self.emit("destroyed", fallen.sum(axis=1))
        self.bomb &= ~landed
        self.terminated |= (self.hp.sum(axis=1) == 0) & (before.sum(axis=1) > 0)
        return damaged

    def draw(self, canvas: np.ndarray) -> None:
        """Static layer (sky, buildings, lives), then raiders, bombs, shot and cannon."""
        canvas[:] = self.background
        pal = self._vpal  # 3-byte colours
        # Raiders show once fully on screen (they come down from above it).
        shown = self.alive & (self.ey >= 0)
        if np.count_nonzero(shown):
            ex, ey = self.ex, self.ey  # Stamp truncates them to ints
            if self.num_envs == 1:
                RAIDERS[self.kind[0]](canvas, ey, ex, pal[:, ENEMY], alive=shown, inside=True)
            else:
                for k, shape in enumerate(RAIDERS):
                    of_kind = shown & (self.kind == k)[:, None]
                    if np.count_nonzero(of_kind):
                        shape(canvas, ey, ex, pal[:, ENEMY], alive=of_kind, inside=True)
        if np.count_nonzero(self.bomb):
            BOMB_SPRITE(canvas, self.by, self.bx, pal[:, BOMB], alive=self.bomb, inside=True)
        if np.count_nonzero(self.shot):
            SHOT_SPRITE(
                canvas,
                self.sy[:, None],
                self.sx[:, None],
                pal[:, SHOT],
                alive=self.shot[:, None],
                inside=True,
            )
        CANNON(canvas, self._player_y, self.px[:, None], pal[:, PLAYER], inside=True)

    def draw_one(self, canvas: np.ndarray) -> None:
        """Scalar twin of :meth:`draw` for the single game: the same sprites in the same order.

        Positions truncate to ints like the batched stamps; each sprite's pixels come from a table
        (:data:`_PIXELS`) and each kind of sprite is written with one ``put``.
        """
        canvas[:] = self.background
        pixels = canvas.view(RGB).ravel()  # one 3-byte element per pixel (a view)
        colors = self.packed  # (1, n_colors) packed palette
        # Raiders show once fully on screen (they come down from above it).
        raiders = [
            int(y) * W + int(x)
            for y, x, a in zip(self.ey.tolist()[0], self.ex.tolist()[0], self.alive.tolist()[0], strict=True)
            if a and y >= 0
        ]
        if raiders:
            pixels.put(_PIXELS[RAIDER_SHAPES[self.kind.item()]].take(raiders, 0), colors[:, ENEMY])
        bombs = [
            int(y) * W + int(x)
            for y, x, b in zip(self.by.tolist()[0], self.bx.tolist()[0], self.bomb.tolist()[0], strict=True)
            if b
        ]
        if bombs:
            pixels.put(_PIXELS[BOMB_SHAPE].take(bombs, 0), colors[:, BOMB])
        if self.shot.item():
            pixels.put(_PIXELS[SHOT_SHAPE][int(self.sy.item()) * W + int(self.sx.item())], colors[:, SHOT])
        pixels.put(_PIXELS[CANNON_SHAPE][PLAYER_Y * W + int(self.px.item())], colors[:, PLAYER])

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
