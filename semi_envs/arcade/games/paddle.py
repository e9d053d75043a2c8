"""Paddle: a Breakout-like game whose ONLY sound is one click on any contact.

This is the paper's "trivial multisensory association" failure mode: the ball touching a wall, a
brick or the paddle all make the same click (one per step, however many contacts), so audio carries
almost no information beyond "the ball touched something". Losing a ball is silent.

It is also the engine's template game: short, batch-native, every hook used once.

Example:
    >>> import gymnasium as gym
    >>> import semi_envs
    >>> env = gym.make("SEMI/Paddle-AV-v0")
    >>> obs, info = env.reset(seed=1)
    >>> obs, reward, terminated, truncated, info = env.step(1)  # FIRE launches the ball
    >>> env.unwrapped.game.actions
    ('NOOP', 'FIRE', 'RIGHT', 'LEFT')
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from semi_envs.arcade.audio import SoundRange
from semi_envs.arcade.engine import ArcadeEnv, ArcadeGame, ArcadeVectorEnv
from semi_envs.arcade.raster import hspan

__all__ = ["PaddleEnv", "PaddleGame", "PaddleVectorEnv"]

NOOP, FIRE, RIGHT, LEFT = range(4)
# Layout of the 64 x 64 canvas.
LEFT_X, RIGHT_X, TOP_Y = 2, 62, 2  # inside of the walls
BRICK_TOP, BRICK_ROWS, BRICK_COLS, CELL_H, CELL_W = 8, 8, 15, 3, 4
PADDLE_Y = 58
SERVE_WAIT = 64  # steps before the ball launches by itself
# Palette roles: 0 background, 1 walls, 2 paddle, 3 ball, 4.. brick rows.
WALL, PADDLE, BALL_C, BRICK0 = 1, 2, 3, 4


class PaddleGame(ArcadeGame):
    """Batch-native Breakout-like game (see the module docstring).

    Generation parameters drawn at each reset (per env): palette; the click (once for the game unless
    ``sound_design`` says otherwise; kind ``click`` or a
    very short ``noise`` burst, 500-6000 Hz, 2-12 ms, gain 0.3-0.7); brick rows 3-``max_rows`` at a
    row offset 0-2, holes with probability 0-0.3 (mirror-symmetric layouts half the time); points per
    row (1, 3, 5, 7 from the bottom pair upwards); paddle width 8-12 px; paddle speed 2-3 px/step;
    ball speed 1.0-1.5 px/step.

    The single env runs scalar twins (:meth:`update_one`, :meth:`draw_one`: the same rules on
    Python scalars, checked step by step against ``update``/``draw`` by ``tests/test_arcade_twins.py``);
    the vector env runs the batched ``update``/``draw``.
    """

    actions = ("NOOP", "FIRE", "RIGHT", "LEFT")
    events = ("wall", "brick", "paddle", "miss", "clear")
    sounds = {"click": SoundRange(kinds=("click", "noise"), freq=(500.0, 6000.0), sweep=(1.5, 3.0),
                                  duration=(0.002, 0.012), attack=(0.0005, 0.001), gain=(0.3, 0.7))}
    event_sounds = {"wall": "click", "brick": "click", "paddle": "click", "miss": None, "clear": None}
    sound_cap = 1  # one click per step, however many contacts
    n_colors = BRICK0 + BRICK_ROWS
    start_lives = 3
    option_defaults: dict[str, Any] = {"max_rows": 6}

    def validate_options(self, opts: dict[str, Any]) -> None:
        """``max_rows`` must be an int in [3, 8]."""
        m = opts["max_rows"]
        if not isinstance(m, (int, np.integer)) or not 3 <= m <= BRICK_ROWS:
            raise ValueError(f"max_rows={m!r} must be an int in [3, {BRICK_ROWS}]")

    def allocate(self) -> None:
        """State: bricks grid, points per row, paddle, ball, and the static background layer."""
        self.bricks = self.zeros(BRICK_ROWS, BRICK_COLS, dtype=bool)
        self.points = self.zeros(BRICK_ROWS, dtype=np.int64)
        self.paddle_x = self.zeros()
        self.paddle_w = self.zeros()
        self.paddle_v = self.zeros()
        self.ball = self.zeros(2)  # (y, x) of the ball's top-left pixel
        self.vel = self.zeros(2)  # zero while serving
        self.speed = self.zeros()
        self.in_play = self.zeros(dtype=bool)
        self.wait = self.zeros(dtype=np.int64)
        self.background = self.zeros(*self.canvas_shape, 3, dtype=np.uint8)
        self._envs = np.arange(self.num_envs)
        self._pix0 = self._envs * (64 * 64)

    def _layout(self, i: int, rng: np.random.Generator) -> None:
        rows = int(rng.integers(3, self.opts["max_rows"] + 1))
        offset = min(int(rng.integers(0, BRICK_ROWS - rows + 1)), 2)
        holes = rng.uniform(0.0, 0.3)
        grid = rng.uniform(size=(BRICK_ROWS, BRICK_COLS)) >= holes
        if rng.uniform() < 0.5:
            grid[:, BRICK_COLS // 2 + 1 :] = grid[:, : BRICK_COLS // 2][:, ::-1]
        grid[:offset] = False
        grid[offset + rows :] = False
        if not grid.any():
            grid[offset] = True
        self.bricks[i] = grid
        # Bottom rows are worth 1, then 3, 5, 7 for each pair of rows above.
        depth = (offset + rows - 1 - np.arange(BRICK_ROWS)) // 2
        self.points[i] = 1 + 2 * np.clip(depth, 0, 3)
        # Static layer: walls and bricks.
        pal = self.palettes[i]
        bg = self.background[i]
        bg[:] = pal[0]
        bg[:TOP_Y] = pal[WALL]
        bg[:, :LEFT_X] = pal[WALL]
        bg[:, RIGHT_X:] = pal[WALL]
        for r, c in zip(*np.nonzero(grid), strict=True):
            y0, x0 = BRICK_TOP + r * CELL_H, LEFT_X + c * CELL_W
            bg[y0 : y0 + CELL_H - 1, x0 : x0 + CELL_W - 1] = pal[BRICK0 + r]

    def generate(self, i: int, rng: np.random.Generator) -> None:
        """Draw env ``i``'s bricks, paddle and ball parameters."""
        self._layout(i, rng)
        self.paddle_w[i] = rng.integers(8, 13)
        self.paddle_x[i] = (LEFT_X + RIGHT_X - self.paddle_w[i]) // 2
        self.paddle_v[i] = rng.uniform(2.0, 3.0)
        self.speed[i] = rng.uniform(1.0, 1.5)
        self.in_play[i] = False
        self.vel[i] = 0.0
        self.wait[i] = 0
        self._serve(self._envs == i)

    def _serve(self, mask: np.ndarray) -> None:
        self.ball[mask, 0] = PADDLE_Y - 2
        self.ball[mask, 1] = np.floor(self.paddle_x[mask] + self.paddle_w[mask] / 2 - 1)

    def update(self, actions: np.ndarray) -> None:
        """Move paddle, serve or move the ball, resolve contacts (each a click)."""
        self.paddle_x = np.minimum(
            np.maximum(self.paddle_x + _MOVE[actions] * self.paddle_v, LEFT_X), RIGHT_X - self.paddle_w
        )
        play = self.in_play
        if np.count_nonzero(play) < self.num_envs:
            serving = ~play
            self.wait += serving
            self._serve(serving)
            launch = serving & ((actions == FIRE) | (self.wait >= SERVE_WAIT))
            if np.count_nonzero(launch):
                u = self.rand(1, launch)[:, 0]
                vx = self.speed * (0.35 + 0.4 * u) * np.where(u < 0.5, -1.0, 1.0)
                vy = -np.sqrt(self.speed**2 - vx**2)
                self.vel[launch, 0] = vy[launch]
                self.vel[launch, 1] = vx[launch]
                self.in_play |= launch
                self.wait[launch] = 0
        old_y = self.ball[:, 0]
        self.ball = pos = self.ball + self.vel
        y, x = pos[:, 0], pos[:, 1]
        vy, vx = self.vel[:, 0], self.vel[:, 1]

        # Walls: reflect position and velocity.
        hit_x = (x < LEFT_X) | (x > RIGHT_X - 2)
        hit_t = y < TOP_Y
        if np.count_nonzero(hit_x) or np.count_nonzero(hit_t):
            x[:] = np.where(x < LEFT_X, 2 * LEFT_X - x, np.where(x > RIGHT_X - 2, 2 * (RIGHT_X - 2) - x, x))
            vx[:] = np.where(hit_x, -vx, vx)
            y[:] = np.where(hit_t, 2 * TOP_Y - y, y)
            vy[:] = np.where(hit_t, -vy, vy)
            self.emit("wall", hit_x | hit_t)

        # Bricks: the cell under the ball's centre.
        if np.count_nonzero(y < BRICK_TOP + BRICK_ROWS * CELL_H):
            r = ((y + 1 - BRICK_TOP) // CELL_H).astype(np.intp)
            c = ((x + 1 - LEFT_X) // CELL_W).astype(np.intp)
            inside = (r >= 0) & (r < BRICK_ROWS) & (c >= 0) & (c < BRICK_COLS)
            rc, cc = np.minimum(np.maximum(r, 0), BRICK_ROWS - 1), np.minimum(np.maximum(c, 0), BRICK_COLS - 1)
            hit_b = inside & self.bricks[self._envs, rc, cc]
            if np.count_nonzero(hit_b):
                self._break(hit_b, rc, cc, old_y)

        # Paddle: crossing its top edge within its span; below it, a miss.
        if np.count_nonzero((y + 2 >= PADDLE_Y) & (vy > 0)):
            self._paddle_or_miss(old_y)

    def _break(self, hit_b: np.ndarray, rc: np.ndarray, cc: np.ndarray, old_y: np.ndarray) -> None:
        y, vy = self.ball[:, 0], self.vel[:, 0]
        self.bricks[hit_b, rc[hit_b], cc[hit_b]] = False
        self.score += np.where(hit_b, self.points[self._envs, rc], 0)
        vy[:] = np.where(hit_b, -vy, vy)
        y[:] = np.where(hit_b, old_y, y)  # back out of the brick row
        self.emit("brick", hit_b)
        for i in np.nonzero(hit_b)[0]:
            y0, x0 = BRICK_TOP + rc[i] * CELL_H, LEFT_X + cc[i] * CELL_W
            self.background[i, y0 : y0 + CELL_H - 1, x0 : x0 + CELL_W - 1] = self.palettes[i, 0]
        cleared = hit_b & ~self.bricks.any(axis=(1, 2))
        for i in np.nonzero(cleared)[0]:  # a new wall of bricks (rare)
            self._layout(i, self.rngs[i])
            self.in_play[i] = False
            self.vel[i] = 0.0
        if np.count_nonzero(cleared):
            self.emit("clear", cleared)
            self._serve(cleared)

    def _paddle_or_miss(self, old_y: np.ndarray) -> None:
        y, x = self.ball[:, 0], self.ball[:, 1]
        vy, vx = self.vel[:, 0], self.vel[:, 1]
        centre = x + 1
        hit_p = (
            (vy > 0) & (old_y + 2 <= PADDLE_Y) & (y + 2 >= PADDLE_Y)
            & (centre >= self.paddle_x - 1) & (centre <= self.paddle_x + self.paddle_w + 1)
        )
        if np.count_nonzero(hit_p):
            offset = np.clip((centre - self.paddle_x - self.paddle_w / 2) / (self.paddle_w / 2 + 1), -1, 1)
            new_vx = self.speed * 0.8 * offset
            vx[:] = np.where(hit_p, new_vx, vx)
            vy[:] = np.where(hit_p, -np.sqrt(self.speed**2 - new_vx**2), vy)
            y[:] = np.where(hit_p, PADDLE_Y - 2, y)
            self.emit("paddle", hit_p)
        miss = y > 63
        if np.count_nonzero(miss):  # the ball leaves the bottom (silent)
            self.lives -= miss
            self.in_play &= ~miss
            self.vel[miss] = 0.0
            self.emit("miss", miss)
            self._serve(miss)

    def draw(self, canvas: np.ndarray) -> None:
        """Background (walls, bricks), paddle and ball."""
        canvas[:] = self.background
        px = self.paddle_x.astype(np.intp)
        hspan(canvas, PADDLE_Y, 2, px, px + self.paddle_w.astype(np.intp), self.rgb(PADDLE))
        by = np.minimum(self.ball[:, 0], 62).astype(np.intp)
        pix = (self._pix0 + by * 64 + self.ball[:, 1].astype(np.intp))[:, None] + _BALL_OFFSETS
        canvas.reshape(-1, 3)[pix] = self.rgb(BALL_C)[:, None, :]


    # ------------------------------------------------------------------ scalar twins (single env)
    # The same rules as update() and its helpers above, in the same order and with the same names,
    # on Python floats read from (and written back to) element 0 of the same state arrays. Squares
    # are written s * s (numpy's ** 2 is np.square: the same correctly rounded product).
    def update_one(self, action: int) -> None:
        """Scalar twin of :meth:`update` for the single game (``B = 1``)."""
        paddle_w = self.paddle_w.item()
        paddle_x = self.paddle_x.item() + _MOVE_ONE[action] * self.paddle_v.item()
        paddle_x = min(max(paddle_x, LEFT_X), RIGHT_X - paddle_w)  # an int bound is stored as a float
        self.paddle_x[0] = paddle_x
        if not self.in_play.item():
            wait = self.wait.item() + 1
            self.wait[0] = wait
            self._serve_one(paddle_x, paddle_w)
            if action == FIRE or wait >= SERVE_WAIT:  # launch
                u = self.rand_one(1)[0]
                speed = self.speed.item()
                vx = speed * (0.35 + 0.4 * u) * (-1.0 if u < 0.5 else 1.0)
                vy = -math.sqrt(speed * speed - vx * vx)
                self.vel[0] = (vy, vx)
                self.in_play[0] = True
                self.wait[0] = 0
        old_y, x = self.ball[0].tolist()
        vy, vx = self.vel[0].tolist()
        y, x = old_y + vy, x + vx

        # Walls: reflect position and velocity.
        hit_x = x < LEFT_X or x > RIGHT_X - 2
        hit_t = y < TOP_Y
        if hit_x or hit_t:
            x = 2 * LEFT_X - x if x < LEFT_X else 2 * (RIGHT_X - 2) - x if x > RIGHT_X - 2 else x
            if hit_x:
                vx = -vx
            if hit_t:
                y = 2 * TOP_Y - y
                vy = -vy
            self.emit_one("wall")
        self.ball[0] = (y, x)
        self.vel[0] = (vy, vx)

        # Bricks: the cell under the ball's centre.
        if y < BRICK_TOP + BRICK_ROWS * CELL_H:
            r = int((y + 1 - BRICK_TOP) // CELL_H)
            c = int((x + 1 - LEFT_X) // CELL_W)
            if 0 <= r < BRICK_ROWS and 0 <= c < BRICK_COLS and self.bricks[0, r, c]:
                self._break_one(r, c, old_y)
                y, vy = self.ball.item(0, 0), self.vel.item(0, 0)  # bounced back, or a new wall served

        # Paddle: crossing its top edge within its span; below it, a miss.
        if y + 2 >= PADDLE_Y and vy > 0:
            self._paddle_or_miss_one(old_y, y, x, vy, paddle_x, paddle_w)

    def _serve_one(self, paddle_x: float, paddle_w: float) -> None:
        """Scalar twin of :meth:`_serve`: the ball waits on the paddle's centre."""
        self.ball[0] = (PADDLE_Y - 2, math.floor(paddle_x + paddle_w / 2 - 1))

    def _break_one(self, r: int, c: int, old_y: float) -> None:
        """Scalar twin of :meth:`_break` for the brick in row ``r``, column ``c``."""
        self.bricks[0, r, c] = False
        self.score[0] += self.points.item(0, r)
        self.vel[0, 0] = -self.vel.item(0, 0)
        self.ball[0, 0] = old_y  # back out of the brick row
        self.emit_one("brick")
        y0, x0 = BRICK_TOP + r * CELL_H, LEFT_X + c * CELL_W
        self.background[0, y0 : y0 + CELL_H - 1, x0 : x0 + CELL_W - 1] = self.palettes[0, 0]
        if not self.bricks[0].any():  # a new wall of bricks (rare)
            self._layout(0, self.rngs[0])
            self.in_play[0] = False
            self.vel[0] = 0.0
            self.emit_one("clear")
            self._serve_one(self.paddle_x.item(), self.paddle_w.item())

    def _paddle_or_miss_one(
        self, old_y: float, y: float, x: float, vy: float, paddle_x: float, paddle_w: float
    ) -> None:
        """Scalar twin of :meth:`_paddle_or_miss` (the ball's new ``y``, ``x``, ``vy`` passed in)."""
        centre = x + 1
        if old_y + 2 <= PADDLE_Y and paddle_x - 1 <= centre <= paddle_x + paddle_w + 1:  # vy > 0, y + 2 >= PADDLE_Y
            speed = self.speed.item()
            offset = (centre - paddle_x - paddle_w / 2) / (paddle_w / 2 + 1)
            offset = -1.0 if offset < -1 else 1.0 if offset > 1 else offset
            new_vx = speed * 0.8 * offset
            self.vel[0] = (-math.sqrt(speed * speed - new_vx * new_vx), new_vx)
            self.ball[0, 0] = y = PADDLE_Y - 2
            self.emit_one("paddle")
        if y > 63:  # the ball leaves the bottom (silent)
            self.lives[0] -= 1
            self.in_play[0] = False
            self.vel[0] = 0.0
            self.emit_one("miss")
            self._serve_one(paddle_x, paddle_w)

    def draw_one(self, canvas: np.ndarray) -> None:
        """Scalar twin of :meth:`draw`: background, then paddle and ball as one rectangle slice each.

        (Two slice assignments cost less than one ``put`` of the 2 x 2 ball: no 3-byte view to make.)
        """
        canvas[:] = self.background
        pal = self.palettes[0]
        px = int(self.paddle_x.item())
        canvas[0, PADDLE_Y : PADDLE_Y + 2, px : px + int(self.paddle_w.item())] = pal[PADDLE]
        by, bx = self.ball[0].tolist()
        by, bx = int(min(by, 62)), int(bx)
        canvas[0, by : by + 2, bx : bx + 2] = pal[BALL_C]


_MOVE = np.array([0.0, 0.0, 1.0, -1.0])  # paddle direction per action
_BALL_OFFSETS = np.array([0, 1, 64, 65])  # the 2 x 2 ball's pixels relative to its top-left
_MOVE_ONE = tuple(_MOVE.tolist())  # the same table for the scalar twin


_DOC_TABLES = """
    ## Observation Space

    | Key | Shape | Dtype | Description |
    |-----|-------|-------|-------------|
    | `image` | `(image_size, image_size, 3)` (default `(64, 64, 3)`) | uint8 | the 64 x 64 canvas, nearest-neighbour resized |
    | `audio` | `(1024,)`, or `(K, 1024)` with `audio_history=K` | float32 in [-1, 1] | 64 ms at 16 kHz: one click if the ball touched anything this step, else silence |

    ## Action Space

    `Discrete(4)`:

    | Action | Meaning |
    |--------|---------|
    | 0 | NOOP |
    | 1 | FIRE (launch the ball; it launches by itself after 64 steps) |
    | 2 | RIGHT |
    | 3 | LEFT |

    ## Rewards

    | Event | Reward |
    |-------|--------|
    | brick broken | 1, 3, 5 or 7 (bottom rows to top rows) |
    | anything else | 0 |

    The reward is the change of `info["score"]`. An episode ends when the 3 lives are lost
    (`terminated`) or after 4,000 steps (`truncated`, the registered time limit). A cleared wall is
    replaced by a new one. `info["events"]` lists this step's events among `wall`, `brick`,
    `paddle`, `miss` and `clear`; only the first three sound (all with the same click).
"""


class PaddleEnv(ArcadeEnv):
    """``SEMI/Paddle-AV-v0``: Breakout-like, one click on any contact (trivial audio-visual association).
    """

    __doc__ = (__doc__ or "") + _DOC_TABLES
    game_class = PaddleGame


class PaddleVectorEnv(ArcadeVectorEnv):
    """Batched ``SEMI/Paddle-AV-v0`` (``gymnasium.make_vec``'s vector entry point)."""

    __doc__ = (__doc__ or "") + _DOC_TABLES
    game_class = PaddleGame
