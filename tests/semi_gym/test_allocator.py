"""reuse_freed_memory: large freed blocks come back without page faults, and the numbers are the same."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

CHILD = """
import json, resource, sys
import torch
from semi_gym.allocator import reuse_freed_memory
ok = reuse_freed_memory() if sys.argv[1] == "reuse" else None
torch.manual_seed(0)
x = torch.randint(0, 256, (256, 3, 64, 64), dtype=torch.uint8)
total = 0.0
for _ in range(3):  # the heap grows to the step's peak once
    y = x.float() / 255.0
    (y - y.mean(0)).square().sum()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for i in range(20):
    y = x[: 256 if i % 2 else 96].float() / 255.0  # two batch sizes, as scoring and training
    total += float((y - y.mean(0)).square().sum())
faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
print(json.dumps({"ok": ok, "faults": faults, "total": total}))
"""


def child(mode: str) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, mode], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="mallopt is glibc's")
def test_freed_blocks_are_reused_without_page_faults():
    plain, reused = child("plain"), child("reuse")
    if not reused["ok"]:
        pytest.skip("this C library has no mallopt (not glibc)")
    # 20 rounds of a few temporaries of 4.7-12.6 MB: fresh pages each round without the setting
    assert plain["faults"] > 20 * 1000
    assert reused["faults"] < 100
    assert reused["total"] == plain["total"]
