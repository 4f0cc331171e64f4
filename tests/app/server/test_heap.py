"""heap.py: the server caps glibc's arenas and fixes its mmap threshold (flat memory across sessions, issue 16 item 7; the
soak measures the effect) unless the user chose a cap, and trimming is always safe to call."""
from __future__ import annotations

import platform

import pytest

from panotrack.app.server.heap import tune_heap, trim_heap


def test_an_option_the_user_chose_is_left_alone(monkeypatch):
    monkeypatch.setenv("MALLOC_ARENA_MAX", "8")
    monkeypatch.setenv("MALLOC_MMAP_THRESHOLD_", "65536")
    assert tune_heap() == {"MALLOC_ARENA_MAX": False, "MALLOC_MMAP_THRESHOLD_": False}


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="glibc only")
def test_on_glibc_both_options_are_set(monkeypatch):
    monkeypatch.delenv("MALLOC_ARENA_MAX", raising=False)
    monkeypatch.delenv("MALLOC_MMAP_THRESHOLD_", raising=False)
    assert tune_heap() == {"MALLOC_ARENA_MAX": True, "MALLOC_MMAP_THRESHOLD_": True}
    trim_heap()
