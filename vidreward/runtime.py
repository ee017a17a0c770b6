"""Process-wide memory-allocator settings, applied at the entry points (the CLI, the test session).

glibc's ``malloc`` serves every block above its mmap threshold (128 KiB to start, adapting up to 32 MiB) with a
fresh ``mmap`` and returns it with ``munmap`` on free, and trims the heap top above 128 KiB back to the kernel. A
PyTorch CPU step allocates and frees tensors of a few MiB dozens of times (a 128-frame 64x64 batch is 6 MiB), so
each one is page-faulted in again: a 300-step training run spent 8.2 s of its 25.7 s in the kernel with glibc's
defaults, 1.9 s of 20.5 s with the settings below (docs/BENCHMARKS.md, "Augmentation and allocator settings").
Keeping freed memory in the heap (as jemalloc and tcmalloc do, which PyTorch's CPU performance guide preloads)
removes that cost; peak memory is unchanged, freed memory is reused rather than returned.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

MMAP_THRESHOLD = 32 << 20  # glibc's largest allowed value (HEAP_MAX_SIZE / 2 on 64-bit)
TRIM_THRESHOLD = 1 << 30
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # <malloc.h>


def keep_freed_memory() -> bool:
    """Raise glibc's mmap and trim thresholds in this process (``mallopt``) and, through the environment, in the
    processes it starts (``MALLOC_MMAP_THRESHOLD_``, ``MALLOC_TRIM_THRESHOLD_``, read by glibc at start-up; values a
    user set are kept). Returns whether this process's allocator took the settings (False off glibc)."""
    os.environ.setdefault("MALLOC_MMAP_THRESHOLD_", str(MMAP_THRESHOLD))
    os.environ.setdefault("MALLOC_TRIM_THRESHOLD_", str(TRIM_THRESHOLD))
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # musl and other libcs without mallopt
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    mmap = _env_int("MALLOC_MMAP_THRESHOLD_", MMAP_THRESHOLD)
    trim = _env_int("MALLOC_TRIM_THRESHOLD_", TRIM_THRESHOLD)
    return bool(mallopt(_M_MMAP_THRESHOLD, mmap)) and bool(mallopt(_M_TRIM_THRESHOLD, trim))


def _env_int(name: str, default: int) -> int:
    try:
        value = int(os.environ[name])
    except ValueError:
        return default
    return value if 0 <= value < 2**31 else default
