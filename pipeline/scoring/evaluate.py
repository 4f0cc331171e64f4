"""Score one tracks file against one annotation file: the paper's metrics, and MOT metrics when
several people are annotated. Reads both files, writes neither."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..config import ScorerConfig
from ..errors import InputError
from ..io.annotations import AnnotationSet, load_annotations
from ..io.tracks_jsonl import TrackLog, read_tracks
from .ground_truth import GroundTruth, build_ground_truth
from .matching import Gate
from .mot import mot_metrics
from .paper_metrics import VideoScore, score_video
from .sanity import pair_problem, suspicions


@dataclass
class Evaluation:
    score: VideoScore
    mot: dict | None  # None when fewer than two people are annotated
    gt: GroundTruth
    strategy: str
    warnings: list[str] = field(default_factory=list)  # sanity.suspicions: another video's tracks?

    def to_json(self, with_sequence: bool = True) -> dict:
        d = self.score.to_json(with_sequence)
        d["warnings"] = list(self.warnings)
        d["strategy"] = self.strategy
        d["gt_source"] = self.gt.source
        d["gt_unusable_annotations"] = self.gt.unusable
        if self.gt.source == "exact":
            d["gt_exact_fallbacks"] = self.gt.exact_fallbacks
        d["mot"] = self.mot
        return d


def evaluate(log: TrackLog, gt: GroundTruth, config: ScorerConfig = ScorerConfig(), name: str = "") -> Evaluation:
    gate = Gate.from_config(config)
    score = score_video(log, gt, gate, config.distance_bin_m, name)
    mot = mot_metrics(log, gt, gate, config.mot_confirmed_only) if len(gt.track_ids) >= 2 else None
    return Evaluation(score, mot, gt, log.strategy)


def evaluate_files(
    tracks_path: str | Path,
    annotations_path: str | Path,
    gt_source: str = "keypoints",
    config: ScorerConfig = ScorerConfig(),
    name: str = "",
    strict: bool = False,
    only_frames=None,
) -> Evaluation:
    """Validate both files against each other, then score.

    InputError when: the video sizes differ, the annotations have no target, no annotated frame
    is in the tracks file at all (surely the wrong pair of files), or (strict) any is missing.
    only_frames: score only these frames (a run over part of a video: its first N frames, or
    every k-th); annotated frames outside it are neither tracked nor lost.
    """
    problem = pair_problem(tracks_path, annotations_path)
    if problem:
        raise InputError(problem)
    ann = load_annotations(annotations_path)
    log = read_tracks(tracks_path)
    where = str(annotations_path)
    check_same_video(log, ann, where)
    gt = build_ground_truth(ann, gt_source, where)
    if only_frames is not None:
        keep = set(only_frames)
        gt.frames = {f: p for f, p in gt.frames.items() if f in keep}
    if gt.target_track_id is None:
        raise InputError(f"{where}: no target: set field 'target_track_id' (or 'is_target' on its annotations)")
    frames = gt.target_frames()
    if not frames:
        raise InputError(f"{where}: the target (track {gt.target_track_id}) has no annotation with a ground position (field 'keypoints': no labelled ankle)")
    missing = [f for f in frames if f not in log.frames]
    if len(missing) == len(frames):
        raise InputError(
            f"{tracks_path}: none of the {len(frames)} annotated frames ({frames[0]}..{frames[-1]}) is in the tracks file "
            f"(its field 'frame' spans {min(log.frames)}..{max(log.frames)}): wrong pair of files?"
        )
    if strict and missing:
        raise InputError(f"{tracks_path}: {len(missing)} annotated frames are not in the tracks file (field 'frame'), first {missing[0]}")
    ev = evaluate(log, gt, config, name or Path(tracks_path).stem)
    ev.warnings = suspicions(tracks_path, ann.video, frames, sorted(log.frames), ev.score.lost_reasons, ev.score.tracked_frames)
    return ev


def check_same_video(log: TrackLog, ann: AnnotationSet, ann_where: str) -> None:
    """InputError when the tracks come from a video of another size than the annotated images."""
    W, H = log.image_size
    for frame, info in sorted(ann.images.items()):
        if (info.width, info.height) != (W, H):
            line = log.lines.get(frame, min(log.lines.values()))
            raise InputError(
                f"{log.path}: line {line}: field 'image_size' is {W}x{H} but {ann_where} image {frame} is "
                f"{info.width}x{info.height}: tracks from a video of another size"
            )
