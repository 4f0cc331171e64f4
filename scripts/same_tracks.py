#!/usr/bin/env python3
"""Are two runs' tracks the same? Compares every tracks JSONL under BEFORE with the file of the same
relative path under AFTER, line by line and field by field, ignoring `timing_ms` (wall time is never
the same twice). A refactor that must not change the tracker (the house issue's "same tracks") is
checked with it on the suite:

    .venv/bin/panotrack bench --strategies full,tiles,roi --max-frames 120 --out before   # old code
    .venv/bin/panotrack bench --strategies full,tiles,roi --max-frames 120 --out after    # new code
    .venv/bin/python scripts/same_tracks.py before after

Both runs on the same machine and backend (`bench.json` says which). Exit 0 when every file is the
same, 1 with the first differences of each file otherwise, 2 when a file is missing on either side.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

IGNORED = frozenset({"timing_ms"})


def strip(value, ignored=IGNORED):
    """The value without the ignored keys, at any depth."""
    if isinstance(value, dict):
        return {k: strip(v, ignored) for k, v in value.items() if k not in ignored}
    if isinstance(value, list):
        return [strip(v, ignored) for v in value]
    return value


def differences(a, b, where: str = "") -> list[str]:
    """Paths at which two JSON values differ (dict keys and list indices), each with both values."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                out.append(f"{where}.{k}: {'missing before' if k not in a else 'missing after'}")
            else:
                out += differences(a[k], b[k], f"{where}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} items before, {len(b)} after"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in differences(x, y, f"{where}[{i}]")]
    return [] if a == b else [f"{where}: {a!r} before, {b!r} after"]


def compare_file(before: Path, after: Path, limit: int = 5) -> list[str]:
    la = before.read_text(encoding="utf-8").splitlines()
    lb = after.read_text(encoding="utf-8").splitlines()
    out = [] if len(la) == len(lb) else [f"{len(la)} lines before, {len(lb)} after"]
    for n, (x, y) in enumerate(zip(la, lb), 1):
        out += [f"line {n}{d}" for d in differences(strip(json.loads(x)), strip(json.loads(y)))]
        if len(out) >= limit:
            break
    return out[:limit]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], allow_abbrev=False)
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--pattern", default="**/*.jsonl", help="which files to compare (glob under each folder)")
    args = ap.parse_args(argv)
    names = {p.relative_to(args.before) for p in args.before.glob(args.pattern)}
    names_after = {p.relative_to(args.after) for p in args.after.glob(args.pattern)}
    if not names:
        print(f"same_tracks: no {args.pattern} under {args.before}", file=sys.stderr)
        return 2
    missing = sorted(names ^ names_after)
    for m in missing:
        print(f"{m}: only {'before' if m in names else 'after'}")
    changed = 0
    for name in sorted(names & names_after):
        diffs = compare_file(args.before / name, args.after / name)
        if diffs:
            changed += 1
            print(f"{name}: differs")
            for d in diffs:
                print(f"  {d}")
    same = len(names & names_after) - changed
    print(f"{same} of {len(names | names_after)} files the same (timing_ms ignored)")
    return 2 if missing else (1 if changed else 0)


if __name__ == "__main__":
    sys.exit(main())
