"""Human-readable reports: the `score` summary and the paper's Table 1 layout (Markdown)."""
from __future__ import annotations

from .paper_metrics import average_scores


def _f(x, nd=3, dash="–"):
    return dash if x is None else f"{x:.{nd}f}"


def score_text(evals) -> str:
    """Plain-text summary of one or more evaluations (the `panotrack score` output)."""
    rows = [f"{'video':<24} {'frames':>6} {'tracked':>7} {'M1':>6} {'M2':>6} {'M3 m':>6} {'range m':>7} {'missing':>7}"]
    for e in evals:
        s = e.score
        rows.append(
            f"{s.name[:24]:<24} {s.annotated_frames:>6} {s.tracked_frames:>7} {s.m1:>6.3f} {s.m2:>6.3f} "
            f"{_f(s.m3):>6} {_f(s.detection_range_m, 1):>7} {len(s.missing_frames):>7}"
        )
    if len(evals) > 1:
        a = average_scores([e.score for e in evals])
        rows.append(f"{'average':<24} {'':>6} {'':>7} {a['M1']:>6.3f} {a['M2']:>6.3f} {_f(a['M3']):>6} {_f(a['detection_range_m'], 1):>7}")
    for e in evals:
        s = e.score
        head = f"{s.name} (ground truth: {e.gt.source}, track ids on target: {s.track_ids or 'none'})"
        rows.append("")
        rows.append(head)
        if s.lost_reasons:
            rows.append("  lost frames: " + ", ".join(f"{k} {v}" for k, v in sorted(s.lost_reasons.items())))
        if s.missing_frames:
            shown = ", ".join(map(str, s.missing_frames[:10])) + (" ..." if len(s.missing_frames) > 10 else "")
            rows.append(f"  annotated frames not in the tracks file (counted lost): {shown}")
        bins = [b for b in s.bins if b.annotated]
        if bins:
            rows.append("  error by distance: " + "; ".join(
                f"{b.lo_m:g}-{b.hi_m:g} m: {_f(b.mean_error_m, 2)} m ({b.tracked}/{b.annotated})" for b in bins))
        if e.mot:
            m = e.mot
            rows.append(
                f"  MOT ({m['people']} people): MOTA {_f(m['mota'])}  MOTP {_f(m['motp'])} m  IDF1 {_f(m['idf1'])}  "
                f"HOTA {_f(m.get('HOTA'))}  switches {m['num_switches']}  FP {m['num_false_positives']}  misses {m['num_misses']}"
            )
    return "\n".join(rows)


def table1_markdown(results: dict, strategies: list[str]) -> str:
    """The paper's Table 1: M1, M2, M3 per video and the average per strategy, then frames per second.

    results[strategy][video] = {"M1", "M2", "M3", "fps", ...}; results[strategy]["average"] too.
    """
    videos = []
    for s in strategies:
        for v in results.get(s, {}):
            if v != "average" and v not in videos:
                videos.append(v)
    heads = [s.upper() for s in strategies]
    out = []
    for key, title, nd, better in (("M1", "M1, normalised tracking time", 2, max),
                                   ("M2", "M2, tracking turnover", 2, max),
                                   ("M3", "M3, localisation error (m)", 3, min)):
        out.append(f"**{title}**\n")
        out.append("| video | " + " | ".join(heads) + " |")
        out.append("|---|" + "---|" * len(heads))
        for v in videos + ["average"]:
            vals = [results.get(s, {}).get(v, {}).get(key) for s in strategies]
            present = [x for x in vals if x is not None]
            best = better(present) if present else None
            cells = [_f(x, nd) if x is None or x != best or len(present) < 2 else f"**{_f(x, nd)}**" for x in vals]
            label = "**average**" if v == "average" else v
            out.append(f"| {label} | " + " | ".join(cells) + " |")
        out.append("")
    out.append("**Processing speed (frames per second, this machine)**\n")
    out.append("| system | FPS |")
    out.append("|---|---|")
    for s in strategies:
        out.append(f"| {s.upper()} | {_f(results.get(s, {}).get('average', {}).get('fps'), 2)} |")
    out.append("")
    return "\n".join(out)


def paper_ordering(results: dict) -> list[dict]:
    """The paper's claims checked on bench results: ROI >= TILES > MPLT on M1 and on M3 (lower
    error is better), and ROI the fastest of the three. holds is None when a value is missing."""

    def avg(s, k):
        return results.get(s, {}).get("average", {}).get(k)

    claims = []
    for key, better in (("M1", lambda a, b: a >= b), ("M3", lambda a, b: a <= b)):
        roi, tiles, mplt = avg("roi", key), avg("tiles", key), avg("mplt", key)
        strict = (lambda a, b: a > b) if key == "M1" else (lambda a, b: a < b)
        have = None not in (roi, tiles, mplt)
        claims.append({
            "claim": f"{key}: ROI {'>=' if key == 'M1' else '<='} TILES {'>' if key == 'M1' else '<'} MPLT",
            "holds": (better(roi, tiles) and strict(tiles, mplt)) if have else None,
            "values": {"roi": roi, "tiles": tiles, "mplt": mplt},
        })
    roi, tiles, mplt = avg("roi", "M3_common"), avg("tiles", "M3_common"), avg("mplt", "M3_common")
    if None not in (roi, tiles, mplt):
        claims.append({"claim": "M3 on the frames all three tracked: ROI <= TILES < MPLT",
                       "holds": roi <= tiles < mplt, "values": {"roi": roi, "tiles": tiles, "mplt": mplt}})
    for key, label in (("people_M1", "all people M1"), ("people_M3", "all people M3")):
        roi, tiles, mplt = avg("roi", key), avg("tiles", key), avg("mplt", key)
        if None in (roi, tiles, mplt):
            continue
        hi = key.endswith("M1")
        claims.append({
            "claim": f"{label} (eq. 7-9 over every annotated person): ROI {'>=' if hi else '<='} TILES {'>' if hi else '<'} MPLT",
            "holds": (roi >= tiles > mplt) if hi else (roi <= tiles < mplt),
            "values": {"roi": roi, "tiles": tiles, "mplt": mplt},
        })
    fps = {s: avg(s, "fps") for s in ("roi", "tiles", "mplt")}
    have = None not in fps.values()
    claims.append({"claim": "FPS: ROI fastest of ROI, TILES, MPLT",
                   "holds": (fps["roi"] >= max(fps["tiles"], fps["mplt"])) if have else None, "values": fps})
    return claims


def ordering_markdown(claims: list[dict]) -> str:
    rows = ["| paper's claim | holds here | values (ROI, TILES, MPLT) |", "|---|---|---|"]
    for c in claims:
        v = c["values"]
        vals = ", ".join(_f(v.get(s), 3) for s in ("roi", "tiles", "mplt"))
        rows.append(f"| {c['claim']} | {'–' if c['holds'] is None else ('yes' if c['holds'] else 'no')} | {vals} |")
    return "\n".join(rows) + "\n"


def mot_markdown(results: dict, strategies: list[str]) -> str:
    """MOTA / MOTP / IDF1 / HOTA per multi-person video and strategy ('' when none)."""
    rows = []
    for s in strategies:
        for v, r in results.get(s, {}).items():
            m = r.get("mot") if v != "average" else None
            if m:
                ap = m.get("all_people") or {}
                rows.append(f"| {v} | {s.upper()} | {m['people']} | {_f(ap.get('M1'), 2)} | {_f(ap.get('M3'))} | {_f(m['mota'])} | "
                            f"{_f(m['motp'])} | {_f(m['idf1'])} | {_f(m.get('HOTA'))} | {m['num_switches']} |")
    if not rows:
        return ""
    head = ["| video | system | people | M1 all | M3 all (m) | MOTA | MOTP (m) | IDF1 | HOTA | ID switches |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    return "\n".join(head + sorted(rows)) + "\n"
