"""PNG plots for the bench (matplotlib, Agg): error vs distance (paper Fig. 6-7) and the per-video
tracked / lost bars with the target's track ids (paper Fig. 5)."""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..io.atomic import atomic_write_bytes
from .matching import TargetMatch
from .paper_metrics import distance_bins

COLOURS = {"full": "tab:gray", "tiles": "tab:orange", "roi": "tab:green", "mplt": "tab:purple"}


def _figure():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    _figure().close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def error_vs_distance(sequences: dict[str, list[TargetMatch]], path: Path, bin_m: float = 1.0) -> Path:
    """Mean localisation error and tracked fraction per distance bin, one line per strategy.

    sequences[strategy] = the per-frame matches of every video pooled.
    """
    plt = _figure()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for name, seq in sequences.items():
        bins = distance_bins(seq, bin_m)
        if not bins:
            continue
        mid = np.array([(b.lo_m + b.hi_m) / 2 for b in bins])
        err = np.array([np.nan if b.mean_error_m is None else b.mean_error_m for b in bins])
        frac = np.array([np.nan if not b.annotated else b.tracked / b.annotated for b in bins])
        c = COLOURS.get(name)
        ax1.plot(mid, err, "o-", color=c, label=name.upper())
        ax2.plot(mid, frac, "s-", color=c, label=name.upper())
    ax1.set_ylabel("localisation error (m)")
    ax1.axhline(1.0, color="k", lw=0.5, ls=":")
    ax1.legend()
    ax1.set_title("Localisation error vs distance from the camera")
    ax2.set_ylabel("tracked fraction")
    ax2.set_xlabel(f"ground-truth distance (m), {bin_m:g} m bins")
    ax2.set_ylim(-0.05, 1.05)
    return _save(fig, path)


def tracked_bars(videos: dict[str, dict[str, list[TargetMatch]]], path: Path) -> Path:
    """videos[video][strategy] = matches: one bar per (video, strategy), blue tracked, red lost,
    the target's track id written where it changes."""
    plt = _figure()
    rows = [(v, s) for v in videos for s in videos[v]]
    fig, ax = plt.subplots(figsize=(10, 0.45 * len(rows) + 1.2))
    labels = []
    for r, (v, s) in enumerate(rows):
        seq = videos[v][s]
        labels.append(f"{v} · {s.upper()}")
        frames = [m.frame for m in seq]
        # each frame's bar reaches the next scored frame (a run with --stride scores every k-th)
        step = int(np.median(np.diff(frames))) if len(frames) > 1 else 1
        widths = [min(b - a, step) for a, b in zip(frames, frames[1:])] + [step]
        for m, w in zip(seq, widths):
            ax.broken_barh([(m.frame, w)], (r - 0.35, 0.7), color="tab:blue" if m.tracked else "tab:red", lw=0)
        last = None
        for m in seq:
            if m.tracked and m.track_id != last:
                ax.text(m.frame, r - 0.42, str(m.track_id), fontsize=6, va="bottom")
                last = m.track_id
    ax.set_yticks(range(len(rows)), labels, fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("frame (blue: target tracked, red: lost; numbers: target track id)")
    ax.set_title("Target tracked / lost per video")
    return _save(fig, path)
