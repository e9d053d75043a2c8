"""Doctest collection: this package's modules import ray, which only the RLlib environment has."""

from __future__ import annotations

import importlib.util

collect_ignore_glob = [] if importlib.util.find_spec("ray") else ["*.py"]
