"""``semi-explore`` and ``python -m semi_gym``: one run (:mod:`semi_gym.explore`) or, with ``campaign``
first, a campaign of runs (:mod:`semi_gym.campaign`).

Example:
    >>> from semi_gym.commands import main
    >>> main(["--help"])  # doctest: +SKIP
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """``semi-explore [options]`` for one run; ``semi-explore campaign FILE [options]`` for a campaign."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["campaign"]:
        from semi_gym.campaign import main as campaign_main

        return campaign_main(argv[1:])
    from semi_gym.explore import main as explore_main

    return explore_main(argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
