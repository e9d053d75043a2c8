"""``python -m semi_gym``: the same as the ``semi-explore`` command."""

from __future__ import annotations

import sys

from semi_gym.commands import main

if __name__ == "__main__":
    sys.exit(main())
