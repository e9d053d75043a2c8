"""Small synthetic multisensory envs for the semi_reward tests (written for the tests, no semi_envs).

* :class:`GridAV`: an agent on a 4x4 grid seen (a lit block in a 16x16 RGB image), heard (a tone
  whose pitch encodes the cell) and sensed (its (x, y) position). In the ``planted`` cells the
  modalities disagree: the tone and the position are those of a random other cell, drawn anew
  at every visit, so no model can learn to align them.
* :class:`Clock`: observations carry ``(episode, t)``; episodes end (truncate) at a known length,
  to check which transitions a vector wrapper scores under each autoreset mode.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

SIDE = 4
CELLS = SIDE * SIDE
AUDIO_LEN = 256


class GridAV(gym.Env):
    metadata = {"render_modes": [], "modalities": {"image": "image", "audio": "audio", "state": "vector"}}

    def __init__(self, planted=(5, 10), episode_length: int = 25, noise: float = 0.05):
        self.planted = frozenset(planted)
        self.episode_length = episode_length
        self.noise = noise
        self.observation_space = spaces.Dict({
            "image": spaces.Box(0, 255, (16, 16, 3), np.uint8),
            "audio": spaces.Box(-1.0, 1.0, (AUDIO_LEN,), np.float32),
            "state": spaces.Box(0.0, 1.0, (2,), np.float32),
        })
        self.action_space = spaces.Discrete(5)
        self.cell = 0
        self.t = 0

    def observe_cell(self, cell: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """The observation of ``cell`` (incongruent when ``cell`` is planted)."""
        img = np.zeros((16, 16, 3), np.uint8)
        r, c = divmod(cell, SIDE)
        img[4 * r:4 * r + 4, 4 * c:4 * c + 4] = (255, 200, 50)
        heard = cell
        if cell in self.planted:
            heard = int(rng.choice([x for x in range(CELLS) if x != cell]))
        t = np.arange(AUDIO_LEN) / AUDIO_LEN
        audio = 0.8 * np.sin(2 * np.pi * (6 + 6 * heard) * t) + self.noise * rng.standard_normal(AUDIO_LEN)
        hr, hc = divmod(heard, SIDE)
        state = np.array([hr, hc], np.float64) / (SIDE - 1) + self.noise * rng.standard_normal(2)
        return {"image": img, "audio": np.clip(audio, -1, 1).astype(np.float32),
                "state": np.clip(state, 0, 1).astype(np.float32)}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.cell = int(self.np_random.integers(CELLS))
        self.t = 0
        return self.observe_cell(self.cell, self.np_random), {"cell": self.cell}

    def step(self, action):
        r, c = divmod(self.cell, SIDE)
        dr, dc = [(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)][int(action)]
        r, c = min(max(r + dr, 0), SIDE - 1), min(max(c + dc, 0), SIDE - 1)
        self.cell = r * SIDE + c
        self.t += 1
        return self.observe_cell(self.cell, self.np_random), 0.0, False, self.t >= self.episode_length, {"cell": self.cell}


class Clock(gym.Env):
    """``state = (episode, t)``; an 8x8 image of t as a second modality; truncates at ``length``."""

    metadata = {"render_modes": [], "modalities": {"state": "vector", "image": "image"}}

    def __init__(self, length: int = 3):
        self.length = length
        self.observation_space = spaces.Dict({
            "state": spaces.Box(0.0, 1000.0, (2,), np.float32),
            "image": spaces.Box(0, 255, (8, 8, 1), np.uint8),
        })
        self.action_space = spaces.Discrete(2)
        self.episode = -1
        self.t = 0

    def _obs(self):
        return {"state": np.array([self.episode, self.t], np.float32),
                "image": np.full((8, 8, 1), min(self.t * 10, 255), np.uint8)}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.episode += 1
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        return self._obs(), 1.0, False, self.t >= self.length, {}
