"""The server process's heap: how glibc's malloc is tuned so that sessions opened and closed all
day leave resident memory flat (issue 16, item 7), and how freed memory is handed back.

Each session runs on threads of its own (worker, 3D publisher, onnxruntime's pool). glibc gives
threads separate arenas, up to 8 per core, and keeps freed blocks in each for reuse; a new session
lands in whichever arenas its new threads get, so a freed session's model buffers and frames stay
resident in one arena while the next session fills another. Measured (`pytest -m soak`, the real
tracker, the 3D view on, 60 cycles): RSS went up and down in ~25 MB steps, 212 -> 277 MB, with
the default; 202 -> 206 MB with at most 2 arenas (and 202 -> 206 MB with a fixed mmap threshold
instead). `tune_heap()` sets the arena cap (mallopt M_ARENA_MAX) unless the user set
MALLOC_ARENA_MAX; `trim_heap()` (malloc_trim) returns what a closed session freed. Both are no-ops
where glibc is not the allocator.
"""
from __future__ import annotations

import os

M_ARENA_MAX = -8  # glibc malloc.h
ARENA_MAX = 2


def _libc():
    import ctypes

    try:
        return ctypes.CDLL("libc.so.6")
    except OSError:
        return None


def tune_heap() -> bool:
    """Cap glibc's arenas at ARENA_MAX (process-wide; affects arenas created from now on).
    True when set; False when the user chose (MALLOC_ARENA_MAX) or this is not glibc."""
    if "MALLOC_ARENA_MAX" in os.environ:
        return False
    libc = _libc()
    if libc is None or not hasattr(libc, "mallopt"):
        return False
    return bool(libc.mallopt(M_ARENA_MAX, ARENA_MAX))


def trim_heap() -> None:
    """Hand freed memory back to the system: glibc keeps a freed model session's and frames'
    blocks for reuse; malloc_trim(0) returns what is free in every arena."""
    libc = _libc()
    if libc is not None and hasattr(libc, "malloc_trim"):
        libc.malloc_trim(0)
