"""The dataset report of a batch run: DIR/batch_report.md and DIR/batch_report.json.

Over every input of the run, the ones tracked now and the ones skipped as already done alike:
- scores, for each input with an annotation file `<name>.json` in --annotations: the paper's
  Table 1 layout (M1, M2, M3 per video and their average, frames per second), the error by
  ground-truth distance pooled over all annotated inputs (paper Fig. 6-7), and the MOT metrics
  of the multi-person ones. Scores are computed here, from the files, on every run: an
  annotation corrected since the tracks were made is scored as it is now, with no re-tracking.
  Each input's scores also go to `<name>.score.json` (what `panotrack score --json` gives).
- speed: each input's tracking frames/s, and the run's throughput: frames tracked in this run /
  the run's wall time (the pool's frames/s, start-up and the report included);
- the inputs that failed, each with its one-line error.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

from panotrack.pipeline.config import ScorerConfig
from panotrack.pipeline.errors import PanotrackError
from panotrack.pipeline.io.atomic import atomic_write_json, atomic_write_text
from panotrack.pipeline.scoring.evaluate import Evaluation, evaluate_files
from panotrack.pipeline.scoring.paper_metrics import average_scores, distance_bins
from panotrack.pipeline.scoring.report import mot_markdown, table1_markdown

from . import manifest
from .inputs import BatchInput
from .task import TaskResult, one_line

REPORT_MD = "batch_report.md"
REPORT_JSON = "batch_report.json"


@dataclass
class Scored:
    name: str
    evaluation: Evaluation | None
    error: str | None  # why the input could not be scored (a mismatched annotation file, ...)


def score_inputs(out: Path, inputs: list[BatchInput], results: dict[str, TaskResult], annotations: Path | None,
                 gt_source: str, max_frames: int | None) -> dict[str, Scored]:
    """Each tracked input with an annotation file scored (module docstring); writes <name>.score.json."""
    scored: dict[str, Scored] = {}
    if annotations is None:
        return scored
    config = ScorerConfig()
    for inp in inputs:
        r = results.get(inp.name)
        ann = annotations / f"{inp.name}.json"
        if r is None or r.status == "failed" or not ann.is_file():
            continue
        tracks = out / manifest.tracks_name(inp.name)
        try:
            ev = evaluate_files(tracks, ann, gt_source, config, name=inp.name,
                                only_frames=range(max_frames) if max_frames else None)
        except PanotrackError as exc:
            scored[inp.name] = Scored(inp.name, None, one_line(exc))
            continue
        atomic_write_json(out / manifest.score_name(inp.name), ev.to_json(with_sequence=True) | {
            "tracks": manifest.tracks_name(inp.name), "annotations": str(ann)})
        scored[inp.name] = Scored(inp.name, ev, None)
    return scored


def _summary(out: Path, name: str) -> dict:
    try:
        return json.loads((out / manifest.summary_name(name)).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def _f(x, nd=2):
    return "–" if x is None else f"{x:.{nd}f}"


def build_report(out: Path, inputs: list[BatchInput], results: dict[str, TaskResult], scored: dict[str, Scored],
                 strategy: str, meta: dict) -> tuple[dict, str]:
    """-> (the JSON document, the Markdown) of the run (module docstring)."""
    rows, failed = [], []
    for inp in inputs:
        r = results[inp.name]
        s = _summary(out, inp.name) if r.status != "failed" else {}
        sc = scored.get(inp.name)
        row = {**inp.to_json(), **r.to_json(), "tracks": manifest.tracks_name(inp.name) if r.status != "failed" else None,
               "frames": s.get("frames", r.frames), "tracking_fps": s.get("fps"), "confirmed_tracks": s.get("confirmed_tracks"),
               "target_id_changes": s.get("target_id_changes"), "skipped_frames": s.get("skipped_frames")}
        if sc is not None:
            row["score"] = None if sc.evaluation is None else sc.evaluation.to_json(with_sequence=False)
            row["score_error"] = sc.error
        rows.append(row)
        if r.status == "failed":
            failed.append({"name": inp.name, "input": str(inp.path), "error": r.error})

    evals = [sc.evaluation for sc in scored.values() if sc.evaluation is not None]
    table: dict = {}
    for row, inp in zip(rows, inputs):
        sc = scored.get(inp.name)
        if sc is None or sc.evaluation is None:
            continue
        v = sc.evaluation.score
        table[inp.name] = {"M1": v.m1, "M2": v.m2, "M3": v.m3, "fps": row["tracking_fps"], "frag": v.frag,
                           "detection_range_m": v.detection_range_m, "frames": row["frames"], "mot": sc.evaluation.mot}
    if table:
        avg = average_scores([e.score for e in evals])
        fps = [(t["frames"], t["fps"]) for t in table.values() if t["fps"]]
        secs = sum(n / f for n, f in fps)
        avg["fps"] = sum(n for n, _ in fps) / secs if secs > 0 else None
        table["average"] = avg
    results_table = {strategy: table} if table else {}
    pooled = [m for e in evals for m in e.score.sequence]
    bins = [b.to_json() for b in distance_bins(pooled, ScorerConfig().distance_bin_m)]

    counts = {k: sum(1 for r in results.values() if r.status == k) for k in ("done", "skipped", "failed")}
    frames_now = sum(r.frames for r in results.values() if r.status == "done")
    wall = meta.get("wall_s") or 0.0
    doc = {
        "out": str(out),
        "strategy": strategy,
        **meta,
        "inputs_total": len(inputs),
        "counts": counts,
        "frames_tracked_this_run": frames_now,
        "throughput_fps": round(frames_now / wall, 3) if wall > 0 and frames_now else None,
        "results": results_table,
        "error_by_distance": bins,
        "inputs": rows,
        "failed": failed,
    }
    return doc, _markdown(doc, results_table, strategy, bins, rows, failed)


def _markdown(doc: dict, results_table: dict, strategy: str, bins: list[dict], rows: list[dict], failed: list[dict]) -> str:
    c = doc["counts"]
    plan = doc.get("plan") or {}
    md = [f"# panotrack batch: {doc['inputs_total']} inputs\n",
          f"Strategy {strategy.upper()}; {c['done']} tracked in this run, {c['skipped']} skipped (already done with these "
          f"settings), {c['failed']} failed. Ran on {doc.get('runner', 'pool')} with {plan.get('workers')} workers × "
          f"{plan.get('inference_threads_per_worker')} inference threads; {doc['frames_tracked_this_run']} frames in "
          f"{_f(doc.get('wall_s'), 1)} s: **{_f(doc['throughput_fps'])} frames/s** over the whole run.\n"]
    if results_table:
        md += ["## Scores (the paper's Table 1 layout)\n", table1_markdown(results_table, [strategy]),
               "## Error by distance (every annotated input)\n",
               "| distance (m) | annotated frames | tracked | tracked fraction | mean error (m) |", "|---|---|---|---|---|"]
        md += [f"| {b['lo_m']:g}–{b['hi_m']:g} | {b['annotated']} | {b['tracked']} | {_f(b['tracked_fraction'])} | "
               f"{_f(b['mean_error_m'], 3)} |" for b in bins if b["annotated"]]
        md.append("")
        mot = mot_markdown(results_table, [strategy])
        if mot:
            md += ["## Multi-person inputs: MOT metrics (ground-plane matching)\n", mot]
    md += ["## Inputs\n", "| input | kind | status | frames | frames/s | confirmed tracks | target id changes | scored |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        scored = "–" if "score" not in r else ("yes" if r["score"] else f"no: {r['score_error']}")
        md.append(f"| {r['name']} | {r['kind']} | {r['status']} | {r['frames'] if r['status'] != 'failed' else '–'} | "
                  f"{_f(r['tracking_fps'])} | {r['confirmed_tracks'] if r['confirmed_tracks'] is not None else '–'} | "
                  f"{r['target_id_changes'] if r['target_id_changes'] is not None else '–'} | {scored} |")
    md.append("")
    if failed:
        md += ["## Failed inputs\n", "| input | error |", "|---|---|"]
        md += [f"| {f['input']} | {f['error'].replace('|', '/')} |" for f in failed]
        md.append("")
    return "\n".join(md)


def write_report(out: Path, doc: dict, md: str) -> None:
    doc = doc | {"written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    atomic_write_json(out / REPORT_JSON, doc)
    atomic_write_text(out / REPORT_MD, md)
