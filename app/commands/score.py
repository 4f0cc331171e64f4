"""`panotrack score TRACKS.jsonl ANNOTATIONS.json [TRACKS2 ANNOTATIONS2 ...]`: the paper's metrics.

M1, M2, M3 (eq. 7-9) per video and averaged, error by distance, detection range, and MOTA / IDF1
/ HOTA when several people are annotated. Reads the files, never writes them.
"""
from __future__ import annotations

import dataclasses
import sys

from panotrack.pipeline.config import ScorerConfig
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.scoring.evaluate import evaluate_files
from panotrack.pipeline.scoring.ground_truth import GT_SOURCES
from panotrack.pipeline.scoring.paper_metrics import average_scores
from panotrack.pipeline.scoring.report import score_text

from ._common import add_json_flag, print_json


def register(sub) -> None:
    p = sub.add_parser(
        "score",
        help="score tracks against ground truth (M1, M2, M3; MOTA, IDF1, HOTA)",
        description="Score tracks JSONL files against annotation files: give one or more TRACKS ANNOTATIONS pairs.",
    )
    p.add_argument("files", nargs="+", metavar="TRACKS.jsonl ANNOTATIONS.json", help="pairs of a tracks file and its annotation file")
    p.add_argument("--gt-source", choices=GT_SOURCES, default="keypoints",
                   help="ground truth from the annotated neck/ankles through the camera model (default, as the paper) "
                        "or the exact 'position' stored by rendered scenes")
    c = ScorerConfig()
    p.add_argument("--gate-bearing", type=float, default=c.gate_bearing_deg, metavar="DEG", help=f"bearing gate (default {c.gate_bearing_deg:g})")
    p.add_argument("--gate-range", type=float, default=c.gate_range_abs_m, metavar="M", help=f"range gate floor (default {c.gate_range_abs_m:g} m)")
    p.add_argument("--gate-range-rel", type=float, default=c.gate_range_rel, metavar="F", help=f"range gate as a fraction of distance (default {c.gate_range_rel:g})")
    p.add_argument("--strict", action="store_true", help="fail when an annotated frame is missing from the tracks file")
    p.add_argument("--sequence", action="store_true", help="with --json: include the per-frame tracked/lost sequence")
    add_json_flag(p)
    p.set_defaults(func=_run)


def _run(args) -> int:
    if len(args.files) % 2:
        raise InputError("score takes pairs: TRACKS.jsonl ANNOTATIONS.json [TRACKS2.jsonl ANNOTATIONS2.json ...]")
    for name, v in (("--gate-bearing", args.gate_bearing), ("--gate-range", args.gate_range), ("--gate-range-rel", args.gate_range_rel)):
        if not v >= 0:
            raise InputError(f"{name} must be >= 0")
    config = dataclasses.replace(ScorerConfig(), gate_bearing_deg=args.gate_bearing, gate_range_abs_m=args.gate_range,
                                 gate_range_rel=args.gate_range_rel)
    pairs = list(zip(args.files[0::2], args.files[1::2]))
    evals = [evaluate_files(t, a, args.gt_source, config, strict=args.strict) for t, a in pairs]
    for (t, _), e in zip(pairs, evals):
        for w in e.warnings:
            print(f"panotrack: warning: {t}: {w}", file=sys.stderr)
    if args.json:
        print_json({
            "videos": [e.to_json(with_sequence=args.sequence) | {"tracks": t, "annotations": a} for e, (t, a) in zip(evals, pairs)],
            "average": average_scores([e.score for e in evals]),
            "gate": dataclasses.asdict(config),
        })
    else:
        print(score_text(evals))
    return 0
