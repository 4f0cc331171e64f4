"""The server process's heap: how glibc's malloc is tuned so that sessions opened and closed all
day leave resident memory flat (issue 16, item 7), and how freed memory is handed back.

Each session runs on threads of its own (worker, 3D publisher, onnxruntime's pool). glibc gives
threads separate arenas, up to 8 per core, and keeps freed blocks in each for reuse; a new session
lands in whichever arenas its new threads get, so a freed session's model buffers and frames stay
resident in one arena while the next session fills another. And glibc's mmap threshold moves up
(to 32 MiB) each time a mapped block is freed, so the next session's large buffers (onnxruntime's
arena chunks, model weights) come from the heap instead, where a block above them pins them.
Measured (the real tracker, the 3D view on, create/play/delete cycles, TestClient): RSS went up
and down in ~25-30 MB steps with the defaults (212 -> 277 MB over 60 cycles); 202 -> 206 MB over
60 with at most 2 arenas, but still one or two 30 MB steps over 200; 202 -> 206 MB over 60 with
a fixed 128 KiB mmap threshold. `tune_heap()` sets both (mallopt M_ARENA_MAX, M_MMAP_THRESHOLD
at 1 MiB: a frame of 640x320 stays on the heap, a model chunk gets a mapping of its own);
README "Reliability" has the 200-cycle figures. `trim_heap()` (malloc_trim) returns what a
closed session freed. No-ops where glibc is not the allocator.
"""
from __future__ import annotations

import os

M_MMAP_THRESHOLD = -3  # glibc malloc.h
M_ARENA_MAX = -8
ARENA_MAX = 2
MMAP_THRESHOLD = 1 << 20  # blocks of 1 MiB and more: their own mapping, unmapped when freed


def _libc():
    import ctypes

    try:
        return ctypes.CDLL("libc.so.6")
    except OSError:
        return None


def tune_heap() -> dict[str, bool]:
    """Process-wide, from now on: at most ARENA_MAX arenas, and a fixed mmap threshold of
    MMAP_THRESHOLD. {option: set}; an option the user chose by its glibc environment variable
    (MALLOC_ARENA_MAX, MALLOC_MMAP_THRESHOLD_) is left alone (False), as is everything off glibc."""
    libc = _libc()
    ok = libc is not None and hasattr(libc, "mallopt")
    done = {}
    for env, option, value in (("MALLOC_ARENA_MAX", M_ARENA_MAX, ARENA_MAX),
                               ("MALLOC_MMAP_THRESHOLD_", M_MMAP_THRESHOLD, MMAP_THRESHOLD)):
        done[env] = bool(ok and env not in os.environ and libc.mallopt(option, value))
    return done


def trim_heap() -> None:
    """Hand freed memory back to the system: glibc keeps a freed model session's and frames'
    blocks for reuse; malloc_trim(0) returns what is free in every arena."""
    libc = _libc()
    if libc is not None and hasattr(libc, "malloc_trim"):
        libc.malloc_trim(0)
