"""What every ``semi_gym`` command line shares: option types that say what is wrong and how to fix it."""

from __future__ import annotations

import argparse
import json
from typing import Any

__all__ = ["json_object"]


def json_object(text: str) -> dict[str, Any]:
    """``argparse`` type of a JSON-object option (``--env-kwargs``, ``--reward-kwargs``).

    Example:
        >>> json_object('{"image_size": 84}')
        {'image_size': 84}
    """
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not valid JSON ({exc}); e.g. '{{\"image_size\": 64}}'") from exc
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError("expected a JSON object, e.g. '{\"image_size\": 64}'")
    return value
