"""Paddle: a Breakout-like game whose ONLY sound is one click on any contact.

This is the paper's "trivial multisensory association" failure mode: the ball touching a wall, a
brick or the paddle all make the same click (one per step, however many contacts), so audio carries
almost no information beyond "the ball touched something". Losing a ball is silent.

It is also the engine's template game: short, every hook used once (see ``docs/writing-a-game.md``).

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
from numba import njit

from semi_envs.arcade.audio import SoundRange
from semi_envs.arcade.engine import ArcadeEnv, ArcadeGame, ArcadeVectorEnv
from semi_envs.arcade.kernels import copy, emit, fill, rand

__all__ = ["PaddleEnv", "PaddleGame", "PaddleVectorEnv"]

NOOP, FIRE, RIGHT, LEFT = range(4)
# Layout of the 64 x 64 canvas.
LEFT_X, RIGHT_X, TOP_Y = 2, 62, 2  # inside of the walls
BRICK_TOP, BRICK_ROWS, BRICK_COLS, CELL_H, CELL_W = 8, 8, 15, 3, 4
PADDLE_Y = 58
SERVE_WAIT = 64  # steps before the ball launches by itself
# Palette roles: 0 background, 1 walls, 2 paddle, 3 ball, 4.. brick rows.
WALL, PADDLE, BALL_C, BRICK0 = 1, 2, 3, 4
EVENTS = ("wall", "brick", "paddle", "miss", "clear")
WALL_E, BRICK_E, PADDLE_E, MISS_E, CLEAR_E = range(len(EVENTS))
MOVE = np.array([0.0, 0.0, 1.0, -1.0])  # paddle direction per action
NEW_WALL = 1  # the kernel's request: a cleared wall needs new bricks (drawn in Python)


# ---------------------------------------------------------------------- the rules (compiled)
@njit(cache=True)
def _serve(i, s):  # noqa: ANN001, ANN201
    """The ball waits on the paddle's centre."""
    s.ball[i, 0] = PADDLE_Y - 2
    s.ball[i, 1] = math.floor(s.paddle_x[i] + s.paddle_w[i] / 2 - 1)


@njit(cache=True)
def update(actions, e, s):  # noqa: ANN001, ANN201  (numba-typed: see semi_envs.arcade.kernels)
    """Move the paddle, serve or move the ball, resolve contacts (each a click)."""
    for i in range(actions.shape[0]):
        if not e.active[i]:  # about to be reset
            continue
        action = actions[i]
        paddle_w = s.paddle_w[i]
        paddle_x = min(max(s.paddle_x[i] + MOVE[action] * s.paddle_v[i], LEFT_X), RIGHT_X - paddle_w)
        s.paddle_x[i] = paddle_x
        if not s.in_play[i]:
            s.wait[i] += 1
            _serve(i, s)
            if action == FIRE or s.wait[i] >= SERVE_WAIT:  # launch
                u = rand(e, i)
                speed = s.speed[i]
                vx = speed * (0.35 + 0.4 * u) * (-1.0 if u < 0.5 else 1.0)
                s.vel[i, 0] = -math.sqrt(speed * speed - vx * vx)
                s.vel[i, 1] = vx
                s.in_play[i] = True
                s.wait[i] = 0
        old_y = s.ball[i, 0]
        vy, vx = s.vel[i, 0], s.vel[i, 1]
        y, x = old_y + vy, s.ball[i, 1] + vx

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
            emit(e, i, WALL_E)
        s.ball[i, 0], s.ball[i, 1] = y, x
        s.vel[i, 0], s.vel[i, 1] = vy, vx

        # Bricks: the cell under the ball's centre.
        if y < BRICK_TOP + BRICK_ROWS * CELL_H:
            r = int((y + 1 - BRICK_TOP) // CELL_H)
            c = int((x + 1 - LEFT_X) // CELL_W)
            if 0 <= r < BRICK_ROWS and 0 <= c < BRICK_COLS and s.bricks[i, r, c]:
                _break(i, r, c, old_y, e, s)
                y, vy = s.ball[i, 0], s.vel[i, 0]  # bounced back, or a new wall served

        # Paddle: crossing its top edge within its span; below it, a miss.
        if y + 2 >= PADDLE_Y and vy > 0:
            centre = x + 1
            if old_y + 2 <= PADDLE_Y and paddle_x - 1 <= centre <= paddle_x + paddle_w + 1:
                speed = s.speed[i]
                offset = min(max((centre - paddle_x - paddle_w / 2) / (paddle_w / 2 + 1), -1.0), 1.0)
                new_vx = speed * 0.8 * offset
                s.vel[i, 0] = -math.sqrt(speed * speed - new_vx * new_vx)
                s.vel[i, 1] = new_vx
                s.ball[i, 0] = y = PADDLE_Y - 2
                emit(e, i, PADDLE_E)
            if y > 63:  # the ball leaves the bottom (silent)
                e.lives[i] -= 1
                s.in_play[i] = False
                s.vel[i, 0] = s.vel[i, 1] = 0.0
                emit(e, i, MISS_E)
                _serve(i, s)


@njit(cache=True)
def _break(i, r, c, old_y, e, s):  # noqa: ANN001, ANN201
    """Break the brick in row ``r``, column ``c``: points, bounce, erase it; a cleared wall is replaced."""
    s.bricks[i, r, c] = False
    e.score[i] += s.points[i, r]
    s.vel[i, 0] = -s.vel[i, 0]
    s.ball[i, 0] = old_y  # back out of the brick row
    emit(e, i, BRICK_E)
    y0, x0 = BRICK_TOP + r * CELL_H, LEFT_X + c * CELL_W
    fill(s.background[i], y0, y0 + CELL_H - 1, x0, x0 + CELL_W - 1, e.palettes[i, 0])
    if not s.bricks[i].any():  # a new wall of bricks (rare): drawn after the step by on_request
        e.request[i] = NEW_WALL
        s.in_play[i] = False
        s.vel[i, 0] = s.vel[i, 1] = 0.0
        emit(e, i, CLEAR_E)
        _serve(i, s)


@njit(cache=True)
def draw(canvas, e, s):  # noqa: ANN001, ANN201
    """Background (walls, bricks), paddle and ball."""
    for i in range(canvas.shape[0]):
        c = canvas[i]
        copy(c, s.background[i])
        px = int(s.paddle_x[i])
        fill(c, PADDLE_Y, PADDLE_Y + 2, px, px + int(s.paddle_w[i]), e.palettes[i, PADDLE])
        by, bx = int(min(s.ball[i, 0], 62.0)), int(s.ball[i, 1])
        fill(c, by, by + 2, bx, bx + 2, e.palettes[i, BALL_C])




class PaddleGame(ArcadeGame):
    """Breakout-like game (see the module docstring): its rules are :func:`update` and :func:`draw`.

    Generation parameters drawn at each reset (per env): palette; the click (once for the game unless
    ``sound_design`` says otherwise; kind ``click`` or a
    very short ``noise`` burst, 500-6000 Hz, 2-12 ms, gain 0.3-0.7); brick rows 3-``max_rows`` at a
    row offset 0-2, holes with probability 0-0.3 (mirror-symmetric layouts half the time); points per
    row (1, 3, 5, 7 from the bottom pair upwards); paddle width 8-12 px; paddle speed 2-3 px/step;
    ball speed 1.0-1.5 px/step.
    """

    actions = ("NOOP", "FIRE", "RIGHT", "LEFT")
    events = EVENTS
    sounds = {"click": SoundRange(kinds=("click", "noise"), freq=(500.0, 6000.0), sweep=(1.5, 3.0),
                                  duration=(0.002, 0.012), attack=(0.0005, 0.001), gain=(0.3, 0.7))}
    event_sounds = {"wall": "click", "brick": "click", "paddle": "click", "miss": None, "clear": None}
    sound_cap = 1  # one click per step, however many contacts
    n_colors = BRICK0 + BRICK_ROWS
    start_lives = 3
    option_defaults: dict[str, Any] = {"max_rows": 6}
    state = {
        "bricks": ((BRICK_ROWS, BRICK_COLS), bool),
        "points": (BRICK_ROWS, np.int64),  # per brick row
        "paddle_x": float,
        "paddle_w": float,
        "paddle_v": float,
        "ball": (2, float),  # (y, x) of the ball's top-left pixel
        "vel": (2, float),  # zero while serving
        "speed": float,
        "in_play": bool,
        "wait": np.int64,  # steps served so far
        "background": ((64, 64, 3), np.uint8),  # static layer: walls and bricks
    }
    update_kernel = update
    draw_kernel = draw

    def validate_options(self, opts: dict[str, Any]) -> None:
        """``max_rows`` must be an int in [3, 8]."""
        m = opts["max_rows"]
        if not isinstance(m, (int, np.integer)) or not 3 <= m <= BRICK_ROWS:
            raise ValueError(f"max_rows={m!r} must be an int in [3, {BRICK_ROWS}]")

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
        _serve(i, self.s)

    def on_request(self, i: int, code: int, rng: np.random.Generator) -> None:
        """A cleared wall: draw the next one (the kernel has served the ball already)."""
        self._layout(i, rng)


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
