"""heap.py: the server caps glibc's arenas (flat memory across sessions, issue 16 item 7; the
soak measures the effect) unless the user chose a cap, and trimming is always safe to call."""
from __future__ import annotations

import platform

import pytest

from app.server.heap import tune_heap, trim_heap


def test_a_users_malloc_arena_max_is_left_alone(monkeypatch):
    monkeypatch.setenv("MALLOC_ARENA_MAX", "8")
    assert tune_heap() is False


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="glibc only")
def test_on_glibc_the_cap_is_set(monkeypatch):
    monkeypatch.delenv("MALLOC_ARENA_MAX", raising=False)
    assert tune_heap() is True
    trim_heap()
