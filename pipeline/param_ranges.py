"""Ranges of configuration values: what `pipeline/config.py` declares beside each section, checked
in one place (`check_config`) for the command line, the server's sessions and `params` alike.

A value outside its range is an InputError naming the parameter, the range and the value:

    params: threads must be an integer in [0, 2] (the cores this process may use), not 100000

Every number must be finite (NaN and infinities are refused everywhere); an integer field takes
only integral numbers; a Literal-typed field only the names of its Literal (checked by config.py).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

from .errors import InputError

CORES = "cores"  # an upper bound: the CPU cores this process may use


def usable_cores() -> int:
    """The cores this process may run on (its affinity mask, else the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not on Linux
        return os.cpu_count() or 1


@dataclass(frozen=True)
class Range:
    """A number in [lo, hi] (open ends with lo_open / hi_open; None = unbounded on that side).

    integer: the value must be integral (3 or 3.0, never 2.5). multiple: it must be a multiple of it.
    hi may be CORES (the cores this process may use, read when checked)."""

    lo: float | None = None
    hi: float | str | None = None
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False
    multiple: int | None = None
    unit: str = ""

    def upper(self) -> float | None:
        return usable_cores() if self.hi == CORES else self.hi

    def describe(self) -> str:
        hi = self.upper()
        lo_s = "-inf" if self.lo is None else f"{self.lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        text = f"{'(' if self.lo_open or self.lo is None else '['}{lo_s}, {hi_s}{')' if self.hi_open or hi is None else ']'}"
        if self.multiple:
            text += f" and a multiple of {self.multiple}"
        if self.unit:
            text += f" {self.unit}"
        if self.hi == CORES:
            text += " (the cores this process may use)"
        return text

    def check(self, name: str, value) -> float | int:
        """value (converted to int for an integer range); InputError naming `name` otherwise."""
        kind = "an integer" if self.integer else "a number"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{name} must be {kind} in {self.describe()}, not {value!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise InputError(f"{name} must be a finite number in {self.describe()}, not {value!r}")
        if self.integer:
            if isinstance(value, float) and not value.is_integer():
                raise InputError(f"{name} must be an integer in {self.describe()}, not {value!r}")
            value = int(value)
        hi = self.upper()
        below = self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo)
        above = hi is not None and (value >= hi if self.hi_open else value > hi)
        if below or above or (self.multiple and value % self.multiple):
            raise InputError(f"{name} must be {kind} in {self.describe()}, not {value!r}")
        return value


@dataclass(frozen=True)
class Pair:
    """Two values, each in `each`; increasing: the first must be below the second (a band)."""

    each: Range
    increasing: bool = False
    optional: bool = False  # None allowed (e.g. "chosen by the strategy")

    def check(self, name: str, value):
        if value is None and self.optional:
            return None
        if not isinstance(value, (tuple, list)) or len(value) != 2:
            raise InputError(f"{name} must be two numbers, each in {self.each.describe()}, not {value!r}")
        a, b = (self.each.check(f"{name}[{i}]", v) for i, v in enumerate(value))
        if self.increasing and not a < b:
            raise InputError(f"{name} must be increasing (first < second), not {tuple(value)!r}")
        return (a, b)


@dataclass(frozen=True)
class Flag:
    """A boolean: true/false (also 1/0 and "true"/"false" as text); anything else is refused."""

    def check(self, name: str, value) -> bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, (int, float)) and not isinstance(value, bool) and value in (0, 1):
            return bool(value)
        if isinstance(value, str) and value.strip().lower() in ("1", "true", "yes", "on", "0", "false", "no", "off"):
            return value.strip().lower() in ("1", "true", "yes", "on")
        raise InputError(f"{name} must be true or false, not {value!r}")


Spec = Range | Pair | Flag

# shorthands for config.py's declarations
UNIT = Range(0.0, 1.0)  # a fraction, probability or similarity


def positive(hi: float, unit: str = "") -> Range:
    """(0, hi]: a length, variance, time or factor that must be above zero."""
    return Range(0.0, hi, lo_open=True, unit=unit)


def between(lo: float, hi: float, unit: str = "") -> Range:
    return Range(lo, hi, unit=unit)


def count(lo: int, hi: int | str) -> Range:
    """An integer in [lo, hi]."""
    return Range(lo, hi, integer=True)


def declare_ranges(cls, **specs: Spec):
    """Attach the ranges of a config section's fields to its class (read by `ranges_of`)."""
    unknown = set(specs) - set(getattr(cls, "__dataclass_fields__", {}))
    if unknown:  # a typo in config.py would silently leave a field unchecked
        raise TypeError(f"{cls.__name__} has no field(s) {', '.join(sorted(unknown))}")
    cls.__param_ranges__ = dict(specs)
    return cls


def ranges_of(cls) -> dict[str, Spec]:
    return dict(getattr(cls, "__param_ranges__", {}))
