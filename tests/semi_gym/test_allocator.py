"""reuse_freed_memory: a training step's large blocks come from the heap and stay there when freed."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

# glibc's mallinfo2: bytes the process holds in mmapped blocks (hblkhd) and on its heap (arena)
CHILD = """
import ctypes, json, resource, sys
import torch
from semi_gym.allocator import reuse_freed_memory

class MallInfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in
                ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks", "fordblks", "keepcost")]

libc = ctypes.CDLL("libc.so.6")
libc.mallinfo2.restype = MallInfo2
ok = reuse_freed_memory() if sys.argv[1] == "reuse" else None
torch.manual_seed(0)
x = torch.randint(0, 256, (256, 3, 64, 64), dtype=torch.uint8)
before = libc.mallinfo2()
y = x.float()  # 12.6 MB: a minibatch of 256 RGB frames as the encoders see it
first_mapped = libc.mallinfo2().hblkhd - before.hblkhd
del y

def step(i):  # a step's temporaries, two batch sizes as scoring and training
    y = x[: 256 if i % 2 else 96].float() / 255.0
    return float((y - y.mean(0)).square().sum())

total = sum(step(i) for i in range(6))  # the heap grows to the steps' peak
settled, faults = libc.mallinfo2(), resource.getrusage(resource.RUSAGE_SELF).ru_minflt
total += sum(step(i) for i in range(6, 16))
after = libc.mallinfo2()
print(json.dumps({"ok": ok, "total": total, "first_mapped": first_mapped,
                  "growth": (after.arena - settled.arena) + (after.hblkhd - settled.hblkhd),
                  "faults": resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults}))
"""
BLOCK = 256 * 3 * 64 * 64 * 4


def child(mode: str) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, mode], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="mallopt and mallinfo2 are glibc's")
def test_large_blocks_come_from_the_heap_and_are_reused():
    plain, reused = child("plain"), child("reuse")
    if not reused["ok"]:
        pytest.skip("this C library has no mallopt (not glibc)")
    assert plain["first_mapped"] >= BLOCK      # glibc's default: a mapping of its own, unmapped when freed
    assert reused["first_mapped"] < BLOCK // 10  # on the heap instead
    # ten steps after the heap settled: less new memory than one block, and a tenth of the faults
    # (where pages are 4 KiB: under transparent huge pages the counts are not comparable)
    assert reused["growth"] < BLOCK, reused
    if plain["faults"] >= 10_000:
        assert reused["faults"] < plain["faults"] / 10, (plain, reused)
    assert reused["total"] == plain["total"]
