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
    ['shoot']
"""

from __future__ import annotations

from typing import Any

import numpy as np

from semi_envs.arcade.audio import SoundRange
from semi_envs.arcade.engine import ArcadeEnv, ArcadeGame, ArcadeVectorEnv
from semi_envs.arcade.raster import blit_at, blit_one, pack_rgb, put_pixels, sprite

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
INVADERS = (  # every design has 10 pixels, so one put() draws a batch of mixed designs
    sprite(".###.", "#.#.#", "##.##"),
    sprite("#.#.#", "#####", ".#.#."),
    sprite("##.##", ".###.", "#.#.#"),
    sprite(".#.#.", "#####", "#.#.#"),
)
CANNON = sprite("..#..", ".###.", "#####")
UFO = sprite(".####.", "######")
SHOT = sprite("#", "#", "#")
BOMB = sprite("#", "#")
INVADER_OFFSETS = np.stack([spr.offsets(W) for spr in INVADERS])  # (designs, 10)
MOVE = np.array([0, 0, 1, -1, 1, -1])
FIRE = np.array([False, True, False, False, True, True])
MOVE_ONE, FIRE_ONE = tuple(MOVE.tolist()), tuple(FIRE.tolist())  # the same tables for the scalar twins
PX_MAX = float(W - 1 - PLAYER_W)  # the cannon's rightmost column, a float as in the batched np.minimum
_ONE = np.ones(1, bool)  # the mask "env 0" of the single game, for the batched helpers a twin calls
# Palette roles.
BG, GROUND, SHIELD, CANNON_C, SHOT_C, BOMB_C, UFO_C, ROW0 = range(8)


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

    The single env runs scalar twins (:meth:`update_one`, :meth:`draw_one`: the same rules on
    Python scalars, checked step by step against ``update``/``draw`` by ``tests/test_arcade_twins.py``);
    the vector env runs the batched ``update``/``draw``.
    """

    actions = ("NOOP", "FIRE", "RIGHT", "LEFT", "RIGHTFIRE", "LEFTFIRE")
    events = ("march", "shoot", "hit", "shield", "death", "ufo", "ufo_hit", "wave")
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

    def allocate(self) -> None:
        """State arrays and the static background layer (shields, ground, lives)."""
        self.alive = self.zeros(ROWS, COLS, dtype=bool)
        self.rel = self.zeros(ROWS * COLS, dtype=np.intp)  # invader pixel offsets from the formation origin
        self.row_points = self.zeros(ROWS, dtype=np.int64)
        self.pitch = self.zeros(2, dtype=np.intp)  # (row pitch, column pitch)
        self.fy = self.zeros(dtype=np.intp)
        self.fx = self.zeros(dtype=np.intp)
        self.fdir = self.zeros(dtype=np.intp)
        self.timer = self.zeros(dtype=np.int64)
        self.period = self.zeros(dtype=np.int64)
        self.n_total = self.zeros(dtype=np.int64)
        self.n_alive = self.zeros(dtype=np.int64)
        self.design = self.zeros(dtype=np.intp)
        self.px = self.zeros()
        self.pspeed = self.zeros()
        self.shot_on = self.zeros(dtype=bool)
        self.shot_y = self.zeros(dtype=np.intp)
        self.shot_x = self.zeros(dtype=np.intp)
        self.bomb_on = self.zeros(N_BOMBS, dtype=bool)
        self.bomb_y = self.zeros(N_BOMBS)
        self.bomb_x = self.zeros(N_BOMBS, dtype=np.intp)
        self.bomb_rate = self.zeros()
        self.bomb_speed = self.zeros()
        self.ufo_on = self.zeros(dtype=bool)
        self.ufo_x = self.zeros(dtype=np.intp)
        self.ufo_dir = self.zeros(dtype=np.intp)
        self.ufo_rate = self.zeros()
        self.ufo_value = self.zeros(dtype=np.int64)
        self.shields = self.zeros(SHIELD_H, W, dtype=bool)
        self.background = self.zeros(*self.canvas_shape, 3, dtype=np.uint8)
        self.row_rgb = self.zeros(ROWS * COLS, 3, dtype=np.uint8)
        # Pixel extents of the living formation relative to its origin (updated on hits/waves).
        self.left_off = self.zeros(dtype=np.intp)
        self.right_off = self.zeros(dtype=np.intp)
        self.bottom_off = self.zeros(dtype=np.intp)
        self._envs = np.arange(self.num_envs)
        # Invader pixels relative to the formation origin, with their env and colour (kept until
        # an invader falls or a wave begins; the origin is added at each frame).
        self._formation_pixels: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._env_pix = np.arange(self.num_envs, dtype=np.intp) * (W * W)

    def make_views(self) -> None:
        """``row_col``: the packed view of ``row_rgb`` that the invaders are drawn with."""
        self.row_col = pack_rgb(self.row_rgb)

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
        r, c = np.divmod(np.arange(ROWS * COLS), COLS)
        self.rel[i] = r * sy * W + c * sx
        self.row_points[i] = np.where(np.arange(ROWS) == 0, 30, np.where(np.arange(ROWS) < 3, 20, 10))
        self.fy[i] = int(rng.integers(8, 14))
        self.fx[i] = (W - (cols - 1) * sx - AW) // 2
        self.fdir[i] = 1 if rng.uniform() < 0.5 else -1
        self.period[i] = self.timer[i] = int(rng.integers(5, 10))
        self.n_total[i] = self.n_alive[i] = rows * cols
        self.design[i] = int(rng.integers(len(INVADERS)))
        self.row_rgb[i] = self.palettes[i, ROW0 + r]
        self._formation_pixels = None
        self._extents(np.arange(self.num_envs) == i)

    def _draw_static(self, i: int) -> None:
        pal = self.palettes[i]
        bg = self.background[i]
        bg[:] = pal[BG]
        bg[GROUND_Y] = pal[GROUND]
        bg[SHIELD_Y : SHIELD_Y + SHIELD_H][self.shields[i]] = pal[SHIELD]
        for k in range(int(max(self.lives[i], 0))):
            bg[62:64, 2 + 4 * k : 4 + 4 * k] = pal[CANNON_C]

    def _erode(self, envs: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> None:
        """Clear shield pixels (row, col) and the one below them in those envs."""
        for rr in (rows, np.minimum(rows + 1, SHIELD_H - 1)):
            self.shields[envs, rr, cols] = False
            self.background[envs, SHIELD_Y + rr, cols] = self.palettes[envs, BG]

    def update(self, actions: np.ndarray) -> None:
        """Cannon, shot, march, bombs, bonus ship."""
        self.px = np.minimum(np.maximum(self.px + MOVE[actions] * self.pspeed, 1.0), W - 1 - PLAYER_W)
        # Fire: one shot in flight at a time.
        fire = FIRE[actions] & ~self.shot_on
        if np.count_nonzero(fire):
            self.shot_on = self.shot_on | fire
            self.shot_y = np.where(fire, PLAYER_Y, self.shot_y)
            self.shot_x = np.where(fire, self.px.astype(np.intp) + PLAYER_W // 2, self.shot_x)
            self.emit("shoot", fire)
        if np.count_nonzero(self.shot_on):
            self._move_shot()
        # March: one step every `period` steps; the period shrinks with the invaders left.
        self.timer -= 1
        beat = (self.timer <= 0) & (self.lives > 0)  # a lost game's formation stands still
        if np.count_nonzero(beat):
            self._march(beat)
        u = self.rand(3)
        if self.opts["bombs"]:
            drop = u[:, 0] < self.bomb_rate
            if np.count_nonzero(drop):
                self._drop_bombs(drop, u[:, 1])
            if np.count_nonzero(self.bomb_on):
                self._move_bombs()
        appear = ~self.ufo_on & (u[:, 2] < self.ufo_rate)
        if np.count_nonzero(appear) or np.count_nonzero(self.ufo_on):
            self._ufo(appear)
        wave = self.n_alive == 0
        if np.count_nonzero(wave):
            for i in np.flatnonzero(wave):
                self._new_wave(i, self.rngs[i])
            self.emit("wave", wave)

    def _move_shot(self) -> None:
        envs = self._envs
        on = self.shot_on
        self.shot_y = self.shot_y - SHOT_SPEED * on
        y, x = self.shot_y, self.shot_x
        # Invaders.
        ry = y - self.fy
        # Within the formation's rows, 0 <= ry < bottom_off: one unsigned comparison (negatives wrap high).
        near = on & (ry.view(np.uintp) < self.bottom_off.view(np.uintp))
        if np.count_nonzero(near):
            self._shot_vs_invaders(near, ry, x)
            on = self.shot_on
        # Shields.
        sr = y - SHIELD_Y
        in_rows = on & (sr.view(np.uintp) < SHIELD_H)  # 0 <= sr < SHIELD_H (unsigned: negatives wrap high)
        if np.count_nonzero(in_rows):
            src = np.minimum(np.maximum(sr, 0), SHIELD_H - 1)
            hit = in_rows & self.shields[envs, src, x]
            if np.count_nonzero(hit):
                self._erode(envs[hit], src[hit], x[hit])
                self.shot_on = on = on & ~hit
                self.emit("shield", hit)
        # Bonus ship.
        if np.count_nonzero(self.ufo_on):
            at_ufo = on & self.ufo_on & (y >= UFO_Y - 2) & (y < UFO_Y + 2) & (x >= self.ufo_x) & (x < self.ufo_x + 6)
            if np.count_nonzero(at_ufo):
                self.score += np.where(at_ufo, self.ufo_value, 0)
                self.ufo_on = self.ufo_on & ~at_ufo
                self.shot_on = on = on & ~at_ufo
                self.emit("ufo_hit", at_ufo)
        self.shot_on = on & (y >= 1)

    def _shot_vs_invaders(self, near: np.ndarray, ry: np.ndarray, x: np.ndarray) -> None:
        envs = self._envs
        on = self.shot_on
        sy, sx = self.pitch[:, 0], self.pitch[:, 1]
        rx = x - self.fx
        r, c = ry // sy, rx // sx
        inside = near & (rx >= 0) & (r < ROWS) & (c < COLS) & (ry % sy < AH) & (rx % sx < AW)
        if np.count_nonzero(inside):
            rc, cc = np.minimum(np.maximum(r, 0), ROWS - 1), np.minimum(np.maximum(c, 0), COLS - 1)
            hit = inside & self.alive[envs, rc, cc]
            if np.count_nonzero(hit):
                self.alive[envs[hit], rc[hit], cc[hit]] = False
                self.n_alive -= hit
                self.score += np.where(hit, self.row_points[envs, rc], 0)
                self.shot_on = on = on & ~hit
                self.emit("hit", hit)
                self._extents(hit)
                self._formation_pixels = None

    def _extents(self, mask: np.ndarray) -> None:
        """Recompute the living formation's pixel extents in the envs of ``mask``."""
        cols_alive = self.alive[mask].any(1)  # (M, C)
        rows_alive = self.alive[mask].any(2)  # (M, R)
        sy, sx = self.pitch[mask, 0], self.pitch[mask, 1]
        self.left_off[mask] = np.argmax(cols_alive, 1) * sx
        self.right_off[mask] = (COLS - 1 - np.argmax(cols_alive[:, ::-1], 1)) * sx + AW
        self.bottom_off[mask] = (ROWS - 1 - np.argmax(rows_alive[:, ::-1], 1)) * sy + AH

    def _march(self, beat: np.ndarray) -> None:
        edge = np.where(self.fdir < 0, self.fx + self.left_off <= 1, self.fx + self.right_off >= W - 1)
        down = beat & edge
        self.fx = self.fx + self.fdir * (beat & ~edge)
        self.fy = self.fy + 2 * down
        self.fdir = np.where(down, -self.fdir, self.fdir)
        # The beat quickens: the next march comes after period * (invaders left / invaders at start).
        wait = np.maximum(1, -(-self.period * self.n_alive // np.maximum(self.n_total, 1)))
        self.timer = np.where(beat, wait, self.timer)
        people = beat & (self.n_alive > 0)
        self.emit("march", people)
        # Invasion: the lowest invaders reach the shields: the game is lost.
        invaded = people & (self.fy + self.bottom_off >= SHIELD_Y)
        if np.count_nonzero(invaded):
            self.lives[invaded] = 0
            self.emit("death", invaded)

    def _drop_bombs(self, drop: np.ndarray, u: np.ndarray) -> None:
        envs = self._envs
        col = np.minimum((u * COLS).astype(np.intp), COLS - 1)
        in_col = self.alive[envs, :, col]  # (B, R)
        has = drop & in_col.any(1)
        free_slot = ~self.bomb_on
        slot = np.argmax(free_slot, 1)
        has &= free_slot[envs, slot]
        if np.count_nonzero(has):
            row = ROWS - 1 - np.argmax(in_col[:, ::-1], 1)
            e = envs[has]
            self.bomb_on[e, slot[has]] = True
            self.bomb_y[e, slot[has]] = (self.fy + row * self.pitch[:, 0] + AH)[has]
            self.bomb_x[e, slot[has]] = (self.fx + col * self.pitch[:, 1] + AW // 2)[has]

    def _move_bombs(self) -> None:
        envs = self._envs
        on = self.bomb_on
        self.bomb_y = self.bomb_y + self.bomb_speed[:, None] * on
        y = self.bomb_y.astype(np.intp) + 1  # the bomb's lower pixel
        x = self.bomb_x
        sr = y - SHIELD_Y
        in_rows = on & (sr.view(np.uintp) < SHIELD_H)  # 0 <= sr < SHIELD_H (unsigned: negatives wrap high)
        if np.count_nonzero(in_rows):
            src = np.minimum(np.maximum(sr, 0), SHIELD_H - 1)
            hit = in_rows & self.shields[envs[:, None], src, x]
            if np.count_nonzero(hit):
                e, k = np.nonzero(hit)
                self._erode(e, src[e, k], x[e, k])
                self.bomb_on = on = on & ~hit
                self.emit("shield", hit.any(1))
        px = self.px.astype(np.intp)[:, None]
        hit_p = on & (y >= PLAYER_Y) & (y < PLAYER_Y + 3) & (x >= px) & (x < px + PLAYER_W)
        dead = hit_p.any(1)
        if np.count_nonzero(dead):
            self.lives -= dead
            self.emit("death", dead)
            self.bomb_on = on = on & ~dead[:, None]
            self.px = np.where(dead, float((W - PLAYER_W) // 2), self.px)
            for i in np.flatnonzero(dead):
                self._draw_static(i)
        self.bomb_on = on & (y < GROUND_Y)

    def _ufo(self, appear: np.ndarray) -> None:
        if np.count_nonzero(appear):
            right = self.rand(1, appear)[:, 0] < 0.5
            self.ufo_on = self.ufo_on | appear
            self.ufo_dir = np.where(appear, np.where(right, 1, -1), self.ufo_dir)
            self.ufo_x = np.where(appear, np.where(right, 0, W - 6), self.ufo_x)
        self.ufo_x = self.ufo_x + self.ufo_dir * self.ufo_on
        self.ufo_on = self.ufo_on & (self.ufo_x >= 0) & (self.ufo_x <= W - 6)
        self.emit("ufo", self.ufo_on)

    def draw(self, canvas: np.ndarray) -> None:
        """Background (shields, ground, lives), invaders, bonus ship, shot, bombs, cannon."""
        canvas[:] = self.background
        if self._formation_pixels is None:  # an invader fell or a wave began: recompute
            alive = self.alive.reshape(self.num_envs, -1)
            rel = (self._env_pix[:, None] + self.rel)[..., None] + INVADER_OFFSETS[self.design][:, None, :]
            env_of = np.nonzero(alive)[0]
            self._formation_pixels = (rel[alive].T, env_of, self.row_col[alive])
        rel_t, env_of, colors = self._formation_pixels
        put_pixels(canvas, rel_t + (self.fy * W + self.fx)[env_of], colors)
        single = self.num_envs == 1  # then a sprite that is drawn at all is alive: no mask needed
        if np.count_nonzero(self.ufo_on):
            on = None if single else self.ufo_on[:, None]
            blit_at(canvas, UFO, (UFO_Y * W + self.ufo_x)[:, None], self.color(UFO_C), on)
        if np.count_nonzero(self.shot_on):
            on = None if single else self.shot_on[:, None]
            blit_at(canvas, SHOT, (np.maximum(self.shot_y, 0) * W + self.shot_x)[:, None], self.color(SHOT_C), on)
        if np.count_nonzero(self.bomb_on):
            blit_at(canvas, BOMB, self.bomb_y.astype(np.intp) * W + self.bomb_x, self.color(BOMB_C), self.bomb_on)
        blit_at(canvas, CANNON, (PLAYER_Y * W + self.px.astype(np.intp))[:, None], self.color(CANNON_C))

    # ------------------------------------------------------------------ scalar twins (single env)
    # The same rules as update() and its helpers above, in the same order and with the same names,
    # on Python scalars read from (and written back to) element 0 of the same state arrays.
    def update_one(self, action: int) -> None:
        """Scalar twin of :meth:`update` for the single game (``B = 1``)."""
        px = self.px.item() + MOVE_ONE[action] * self.pspeed.item()
        px = 1.0 if px < 1.0 else PX_MAX if px > PX_MAX else px
        self.px[0] = px
        # Fire: one shot in flight at a time.
        shot_on = self.shot_on.item()
        if FIRE_ONE[action] and not shot_on:
            self.shot_on[0] = shot_on = True
            self.shot_y[0] = PLAYER_Y
            self.shot_x[0] = int(px) + PLAYER_W // 2
            self.emit_one("shoot")
        if shot_on:
            self._move_shot_one()
        # March: one step every `period` steps; the period shrinks with the invaders left.
        timer = self.timer.item() - 1
        self.timer[0] = timer
        if timer <= 0 and self.lives.item() > 0:  # a lost game's formation stands still
            self._march_one()
        u = self.rand_one(3)
        if self.opts["bombs"]:
            if u[0] < self.bomb_rate.item():
                self._drop_bombs_one(u[1])
            if True in self.bomb_on[0].tolist():
                self._move_bombs_one()
        ufo_on = self.ufo_on.item()
        appear = not ufo_on and u[2] < self.ufo_rate.item()
        if appear or ufo_on:
            self._ufo_one(appear)
        if self.n_alive.item() == 0:
            self._new_wave(0, self.rngs[0])
            self.emit_one("wave")

    def _move_shot_one(self) -> None:
        on = True
        y = self.shot_y.item() - SHOT_SPEED
        self.shot_y[0] = y
        x = self.shot_x.item()
        # Invaders.
        ry = y - self.fy.item()
        if 0 <= ry < self.bottom_off.item():
            self._shot_vs_invaders_one(ry, x)
            on = self.shot_on.item()
        # Shields.
        sr = y - SHIELD_Y
        if on and 0 <= sr < SHIELD_H and self.shields[0, sr, x]:
            self._erode_one(sr, x)
            on = False
            self.emit_one("shield")
        # Bonus ship.
        if on and self.ufo_on.item():
            ufo_x = self.ufo_x.item()
            if UFO_Y - 2 <= y < UFO_Y + 2 and ufo_x <= x < ufo_x + 6:
                self.score[0] += self.ufo_value.item()
                self.ufo_on[0] = False
                on = False
                self.emit_one("ufo_hit")
        self.shot_on[0] = on and y >= 1

    def _shot_vs_invaders_one(self, ry: int, x: int) -> None:
        sy, sx = self.pitch[0].tolist()
        rx = x - self.fx.item()
        r, c = ry // sy, rx // sx
        if rx >= 0 and r < ROWS and c < COLS and ry % sy < AH and rx % sx < AW and self.alive[0, r, c]:
            self.alive[0, r, c] = False
            self.n_alive[0] -= 1
            self.score[0] += self.row_points[0, r].item()
            self.shot_on[0] = False
            self.emit_one("hit")
            self._extents(_ONE)
            self._formation_pixels = None

    def _erode_one(self, row: int, col: int) -> None:
        """Scalar twin of :meth:`_erode`: clear shield pixel (row, col) and the one below it."""
        bg = self.palettes[0, BG]
        for rr in (row, min(row + 1, SHIELD_H - 1)):
            self.shields[0, rr, col] = False
            self.background[0, SHIELD_Y + rr, col] = bg

    def _march_one(self) -> None:
        fx, fy, fdir = self.fx.item(), self.fy.item(), self.fdir.item()
        edge = fx + self.left_off.item() <= 1 if fdir < 0 else fx + self.right_off.item() >= W - 1
        if edge:
            self.fy[0] = fy = fy + 2
            self.fdir[0] = -fdir
        else:
            self.fx[0] = fx + fdir
        # The beat quickens: the next march comes after period * (invaders left / invaders at start).
        n_alive = self.n_alive.item()
        self.timer[0] = max(1, -(-self.period.item() * n_alive // max(self.n_total.item(), 1)))
        if n_alive > 0:
            self.emit_one("march")
            # Invasion: the lowest invaders reach the shields: the game is lost.
            if fy + self.bottom_off.item() >= SHIELD_Y:
                self.lives[0] = 0
                self.emit_one("death")

    def _drop_bombs_one(self, u: float) -> None:
        col = min(int(u * COLS), COLS - 1)
        in_col = self.alive[0, :, col].tolist()
        if True not in in_col:
            return
        bomb_on = self.bomb_on[0].tolist()
        if False not in bomb_on:
            return
        slot = bomb_on.index(False)
        row = ROWS - 1 - in_col[::-1].index(True)
        sy, sx = self.pitch[0].tolist()
        self.bomb_on[0, slot] = True
        self.bomb_y[0, slot] = self.fy.item() + row * sy + AH
        self.bomb_x[0, slot] = self.fx.item() + col * sx + AW // 2

    def _move_bombs_one(self) -> None:
        on = self.bomb_on[0].tolist()
        speed = self.bomb_speed.item()
        bomb_y = self.bomb_y[0].tolist()
        for k in range(N_BOMBS):
            if on[k]:
                bomb_y[k] += speed
                self.bomb_y[0, k] = bomb_y[k]
        ys = [int(by) + 1 for by in bomb_y]  # the bombs' lower pixels
        xs = self.bomb_x[0].tolist()
        # Shields: every bomb is tested before any erodes.
        hit = [on[k] and 0 <= ys[k] - SHIELD_Y < SHIELD_H and bool(self.shields[0, ys[k] - SHIELD_Y, xs[k]]) for k in range(N_BOMBS)]
        if True in hit:
            for k in range(N_BOMBS):
                if hit[k]:
                    self._erode_one(ys[k] - SHIELD_Y, xs[k])
                    on[k] = False
            self.emit_one("shield")
        px = int(self.px.item())
        if any(on[k] and PLAYER_Y <= ys[k] < PLAYER_Y + 3 and px <= xs[k] < px + PLAYER_W for k in range(N_BOMBS)):
            self.lives[0] -= 1
            self.emit_one("death")
            on = [False] * N_BOMBS
            self.px[0] = float((W - PLAYER_W) // 2)
            self._draw_static(0)
        for k in range(N_BOMBS):
            self.bomb_on[0, k] = on[k] and ys[k] < GROUND_Y

    def _ufo_one(self, appear: bool) -> None:
        if appear:
            right = self.rand_one(1)[0] < 0.5
            self.ufo_dir[0] = 1 if right else -1
            self.ufo_x[0] = 0 if right else W - 6
        ufo_x = self.ufo_x.item() + self.ufo_dir.item()  # the ship flies (it is on: it flew or appeared)
        self.ufo_x[0] = ufo_x
        on = 0 <= ufo_x <= W - 6
        self.ufo_on[0] = on
        if on:
            self.emit_one("ufo")

    def draw_one(self, canvas: np.ndarray) -> None:
        """Scalar twin of :meth:`draw` for the single game: the same picture, fewer numpy calls."""
        canvas[:] = self.background
        if self._formation_pixels is None:  # an invader fell or a wave began: recompute
            alive = self.alive.reshape(1, -1)
            rel = self.rel[..., None] + INVADER_OFFSETS[self.design][:, None, :]
            self._formation_pixels = (rel[alive].T, np.nonzero(alive)[0], self.row_col[alive])
        rel_t, _, colors = self._formation_pixels
        put_pixels(canvas, rel_t + (self.fy.item() * W + self.fx.item()), colors)
        packed = self.packed[0]
        if self.ufo_on.item():
            blit_one(canvas, UFO, UFO_Y * W + self.ufo_x.item(), packed[UFO_C])
        if self.shot_on.item():
            blit_one(canvas, SHOT, max(self.shot_y.item(), 0) * W + self.shot_x.item(), packed[SHOT_C])
        bomb_on = self.bomb_on[0].tolist()
        if True in bomb_on:
            bomb_y, bomb_x = self.bomb_y[0].tolist(), self.bomb_x[0].tolist()
            for k in range(N_BOMBS):
                if bomb_on[k]:
                    blit_one(canvas, BOMB, int(bomb_y[k]) * W + bomb_x[k], packed[BOMB_C])
        blit_one(canvas, CANNON, PLAYER_Y * W + int(self.px.item()), packed[CANNON_C])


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
