"""Episodes in the reward contract: where each row of a batch sits in its episode.

Most rewards score a transition by itself. An **episodic** reward (``reward.episodic`` is true:
E3B, NGU, RIDE, episodic pseudo-counts) scores ``O_{t+1}`` against what the agent saw earlier in
the same episode, so it must know which episode each row belongs to and where episodes begin.
The wrappers tell it with :class:`Episodes`: for every row, a stream id (the env's index in a
vector env, the episode's id in RLlib) and whether its ``O_t`` is the first observation of an
episode. Rows of one stream come in time order, within a batch and from batch to batch.

An episodic reward keeps one state per stream in an :class:`EpisodicMemory`. A row that starts an
episode (or whose stream it has not seen) resets its stream's state from ``O_t``; then ``O_{t+1}``
is scored against that state and added to it. This happens when the reward **scores**, also with
``train=False``: the memory is what the agent has seen, not something learned. Without
``episodes`` (a direct ``reward.score(obs, actions, next_obs)``) every row is scored as the first
step of its own episode, which leaves no state behind.

Where the wrappers take the boundary from (docs/rewards.md, "Episodes"):

* ``reset()`` starts every env's episode; ``reset(options={"reset_mask": m})`` the masked ones;
* Gymnasium ``NEXT_STEP``: the row after the masked fake step starts the new episode;
* Gymnasium ``SAME_STEP`` and SB3's ``VecEnv``: the row after a done one (its ``O_t`` is the reset
  observation the done step returned);
* RLlib: the first row of an episode chunk whose ``t_started`` is 0.

Example:
    >>> import numpy as np
    >>> ep = Episodes.of_envs([True, False])
    >>> ep.ids.tolist(), ep.starts.tolist()
    ([0, 1], [True, False])
    >>> memory = EpisodicMemory()
    >>> add = lambda seen, i: seen.append(i) or len(seen)  # the row's value: frames seen so far
    >>> memory.run(ep, 2, begin=lambda i: [], step=add)
    [1, 1]
    >>> memory.run(Episodes.of_envs([False, True]), 2, begin=lambda i: [], step=add)
    [2, 1]
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Episodes", "EpisodicMemory", "check_episodes"]


@dataclass(frozen=True)
class Episodes:
    """The episode of each row of a batch.

    Attributes:
        ids: ``(B,)`` stream of each row (hashable values: env indices, episode ids).
        starts: ``(B,)`` bool, whether the row's ``O_t`` is the first observation of an episode.
    """

    ids: np.ndarray
    starts: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "ids", np.asarray(self.ids).reshape(-1))
        object.__setattr__(self, "starts", np.asarray(self.starts, dtype=bool).reshape(-1))

    @classmethod
    def of_envs(cls, starts: Sequence[bool] | np.ndarray, envs: Sequence[int] | np.ndarray | None = None) -> Episodes:
        """Rows that are envs ``envs`` (default ``0..B-1``) of a vector env, ``starts`` per row."""
        starts = np.asarray(starts, dtype=bool).reshape(-1)
        ids = np.arange(len(starts)) if envs is None else np.asarray(envs).reshape(-1)
        return cls(ids, starts)

    def __len__(self) -> int:
        return len(self.starts)

    def take(self, rows: np.ndarray | slice) -> Episodes:
        """The rows ``rows`` of this batch (e.g. a chunk, or the valid rows)."""
        return Episodes(self.ids[rows], self.starts[rows])


def check_episodes(episodes: Any, rows: int, owner: str) -> Episodes | None:
    """``episodes`` as :class:`Episodes` for a batch of ``rows`` rows (``None`` stays ``None``).

    Example:
        >>> check_episodes(Episodes.of_envs([True]), 2, "E3B")  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ValueError: E3B got episodes for 1 rows but the batch has 2...
    """
    if episodes is None:
        return None
    if not isinstance(episodes, Episodes):
        raise TypeError(f"{owner} needs episodes=semi_reward.Episodes(ids, starts), got {type(episodes).__name__}. "
                        "Fix: build it with Episodes.of_envs(starts) (one row per env).")
    if len(episodes.ids) != rows or len(episodes.starts) != rows:
        raise ValueError(f"{owner} got episodes for {len(episodes.starts)} rows but the batch has {rows}. Fix: pass "
                         "one stream id and one start flag per transition (Episodes.take(rows) selects rows).")
    return episodes


class EpisodicMemory:
    """One state per stream (env or episode), reset where an episode begins.

    Args:
        max_streams: most streams kept; the least recently used is dropped beyond it (RLlib's
            episode ids are new in every episode, so a stream ends and is never seen again).
    """

    def __init__(self, max_streams: int = 4096):
        self.max_streams = int(max_streams)
        self.states: OrderedDict[Hashable, Any] = OrderedDict()

    def run(self, episodes: Episodes | None, rows: int, begin: Callable[[int], Any],
            step: Callable[[Any, int], Any]) -> list[Any]:
        """For each of the ``rows`` rows ``i`` in order: ``begin(i)`` a fresh state (from ``O_t``) if the row starts
        an episode or its stream is new, then ``step(state, i)`` (score ``O_{t+1}`` and add it).

        ``begin`` returns the new state; ``step`` may change the state in place and returns the
        row's value. Without ``episodes`` each row gets its own fresh state, kept nowhere.
        """
        if episodes is None:
            return [step(begin(i), i) for i in range(rows)]
        out = []
        for i, (sid, start) in enumerate(zip(episodes.ids.tolist(), episodes.starts.tolist(), strict=True)):
            state = None if start else self.states.get(sid)
            if state is None:
                state = begin(i)
                self.states[sid] = state
            self.states.move_to_end(sid)
            out.append(step(state, i))
        while len(self.states) > self.max_streams:
            self.states.popitem(last=False)
        return out

    def fresh_rows(self, episodes: Episodes | None, rows: int) -> np.ndarray:
        """The rows that :meth:`run` will ``begin`` a state at (so their ``O_t`` can be encoded in
        one batch first)."""
        if episodes is None:
            return np.arange(rows)
        seen = set(self.states)
        fresh = []
        for i, (sid, start) in enumerate(zip(episodes.ids.tolist(), episodes.starts.tolist(), strict=True)):
            if start or sid not in seen:
                fresh.append(i)
                seen.add(sid)
        return np.asarray(fresh, dtype=np.int64)

    def clear(self) -> None:
        """Forget every stream (each one's next row starts a new episode)."""
        self.states.clear()

    def state_dict(self) -> dict[str, Any]:
        """The streams' states in order (saved with the reward, so a resume goes on mid-episode)."""
        return {"streams": list(self.states.items())}

    def load_state_dict(self, state: dict[str, Any] | None) -> None:
        """Restore :meth:`state_dict` (``None``: no stream)."""
        self.states = OrderedDict(() if state is None else state["streams"])

    def __len__(self) -> int:
        return len(self.states)

    def __iter__(self) -> Iterator[Hashable]:
        return iter(self.states)
