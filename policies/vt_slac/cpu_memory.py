"""Keep freed memory in the process for reuse: glibc malloc tuning for CPU training, set once at program start-up.

glibc serves each allocation above its mmap threshold (128 KiB, rising to at most 32 MiB) with a fresh ``mmap``
and hands it back to the kernel on ``free``. A SLAC update allocates and frees hundreds of activation tensors of
several MiB, so without this every one of them is page-faulted in again, one 4 KiB page at a time, in every
update. Raising the mmap and trim thresholds keeps those blocks in the heap, where the next update reuses them
(``benchmarks/allocator_ab.py`` measures the whole update both ways). The cost: the process keeps its peak heap
instead of returning it to the system.

It is process-wide, so it belongs to the program, not to a model: the ``vt-slac`` app and the benchmarks call
``reuse_freed_memory()`` at start-up; building a ``SLAC`` does not. Idempotent; a no-op returning False where the
C library is not glibc.
"""

from __future__ import annotations

import ctypes
import functools
import sys

_M_TRIM_THRESHOLD = -1  # mallopt parameter numbers from glibc's malloc.h
_M_MMAP_THRESHOLD = -3
_GLIBC_DEFAULT_THRESHOLD = 128 * 1024
_KEEP_BYTES = 1 << 30  # blocks up to 1 GiB come from the heap; its free top goes back only beyond 2 GiB


class _MallInfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in
                ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks", "fordblks",
                 "keepcost")]


@functools.cache
def _glibc():
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return None
    if not (hasattr(libc, "gnu_get_libc_version") and hasattr(libc, "mallopt")):
        return None
    if hasattr(libc, "mallinfo2"):
        libc.mallinfo2.restype = _MallInfo2
    return libc


def reuse_freed_memory(enable: bool = True) -> bool:
    """Make glibc keep large freed blocks for reuse.

    ``enable=False`` sets glibc's initial 128 KiB thresholds back and trims the heap, but they stay static: glibc
    has no way back to its dynamic threshold. Returns whether glibc accepted the setting.
    """
    libc = _glibc()
    if libc is None:
        return False
    mmap_threshold = _KEEP_BYTES if enable else _GLIBC_DEFAULT_THRESHOLD
    trim_threshold = 2 * _KEEP_BYTES - 1 if enable else _GLIBC_DEFAULT_THRESHOLD
    ok = libc.mallopt(_M_MMAP_THRESHOLD, mmap_threshold) == 1 and libc.mallopt(_M_TRIM_THRESHOLD, trim_threshold) == 1
    if not enable:
        libc.malloc_trim(0)
    return ok


def mmapped_bytes() -> int | None:
    """Bytes glibc currently holds in separate mmapped blocks (None without glibc's mallinfo2)."""
    libc = _glibc()
    if libc is None or not hasattr(libc, "mallinfo2"):
        return None
    return int(libc.mallinfo2().hblkhd)


__all__ = ["mmapped_bytes", "reuse_freed_memory"]
