"""Keep freed memory in the process, so that a training step's large tensors stop page-faulting.

A training step allocates and frees tensors of several MB (a minibatch of 256 64x64 RGB images in
float32 is 12.6 MB, and each elementwise op on it makes one more). glibc's ``malloc`` serves such
blocks with ``mmap`` and gives them back to the kernel when they are freed, so every step touches
fresh pages: about 10,000 page faults and 25-35 ms of system time in one 200 ms SEMI training step
on the project machine (``benchmarks/RESULTS.md``, "The training loop"). Two ``mallopt`` settings
make glibc keep freed blocks on its heap and reuse them: next to no faults once the heap has grown
to a step's peak, the same numbers (only where the memory comes from changes), and about the same
peak memory (a 2,048-step ``semi-explore`` run of SEMI(PA) on FetchPush-RGBD: 1,263 MB against
1,237 MB). The commands call :func:`reuse_freed_memory` once at start-up; it does nothing where the
C library is not glibc.

Example:
    >>> from semi_gym.allocator import reuse_freed_memory
    >>> reuse_freed_memory() in (True, False)
    True
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

__all__ = ["reuse_freed_memory"]

# glibc's <malloc.h>
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
# mmap only above 32 MiB, glibc's largest threshold on 64-bit (a larger value is refused); keep up to
# 1 GiB of freed heap before trimming it
_MMAP_ABOVE = 32 * 1024 * 1024
_TRIM_ABOVE = 1024 * 1024 * 1024


def reuse_freed_memory() -> bool:
    """Make glibc's ``malloc`` reuse freed blocks of up to 32 MiB instead of unmapping them.

    Returns:
        ``True`` when both settings took effect; ``False`` on a C library without ``mallopt``
        (macOS, Windows, musl), where nothing changes.
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, _MMAP_ABOVE)) and bool(mallopt(_M_TRIM_THRESHOLD, _TRIM_ABOVE))
