"""`panotrack detect`: people (keypoints, box, neck, ankle, bearing, ground position) in an image,
a video or a folder of frames, with the FULL, TILES or ROI strategy."""
from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import cv2

from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.config import STRATEGY_NAMES, CameraConfig, DetectorConfig, check_section
from panotrack.pipeline.detection.draw import draw_detections
from panotrack.pipeline.detection.pose import PoseEstimator
from panotrack.pipeline.detection.strategies import make_strategy
from panotrack.pipeline.errors import InputError
from panotrack.pipeline.io.atomic import atomic_write_bytes, atomic_write_json, writable_target
from panotrack.pipeline.io.sources import Frame
from panotrack.pipeline.types import DetectionResult

from ..robot_io import add_bag_input_flags, open_input
from ._common import add_backend_flags, add_json_flag, add_model_flag, backend_config, print_json

SAMPLE_NAME = "sample panorama (bus.jpg and zidane.jpg reprojected, one person on the seam)"


def register(sub) -> None:
    p = sub.add_parser("detect", help="detect people in an equirectangular image, video or folder of frames")
    p.add_argument("input", nargs="?", default=None, metavar="IMAGE_OR_VIDEO",
                   help="image, video file, folder of frames or ROS bag (default: the project's sample panorama)")
    p.add_argument("--strategy", choices=STRATEGY_NAMES, default="tiles", help="detection strategy (default: tiles)")
    p.add_argument("--out", metavar="FILE", default=None, help="write the detections as JSON to FILE (atomically)")
    p.add_argument("--overlay", metavar="IMAGE", default=None, help="save the last frame with detections drawn on it")
    p.add_argument("--max-frames", type=int, default=None, metavar="N", help="stop after N frames")
    p.add_argument("--fov", type=float, nargs=2, default=None, metavar=("H_DEG", "V_DEG"),
                   help="field of view the frames span (default 360 180)")
    p.add_argument("--tile-input", default=None, metavar="WxH", help="model input size for each tile (multiples of 32)")
    p.add_argument("--no-spinning", action="store_true",
                   help="idle onnxruntime threads sleep instead of busy-waiting (slower alone, faster on a busy CPU)")
    add_bag_input_flags(p, odometry=False)
    add_model_flag(p)
    add_backend_flags(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def parse_size(text: str, what: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise InputError(f"{what} {text!r} must look like 544x352") from None
    if w <= 0 or h <= 0 or w % 32 or h % 32:
        raise InputError(f"{what} {text!r}: both sides must be positive multiples of 32")
    if w > 4096 or h > 4096:  # a 32000x32000 input would need ~34 GiB
        raise InputError(f"{what} {text!r}: each side must be at most 4096")
    return w, h


def frames_of(args):
    """-> (frame iterator, description, source or None)."""
    if args.input is None:
        from panotrack.pipeline.scenes.photo_panoramas import default_sample

        if args.image_topic is not None:
            raise InputError("--image-topic needs a ROS bag as input")
        return iter([Frame(0, 0.0, default_sample().image)]), SAMPLE_NAME, None
    src = open_input(args, args.input)
    return src, str(args.input), src


def run(args) -> int:
    if args.max_frames is not None and args.max_frames <= 0:
        raise InputError("--max-frames must be a positive number of frames")
    cam_cfg = CameraConfig() if args.fov is None else replace(CameraConfig(), fov_h_deg=args.fov[0], fov_v_deg=args.fov[1])
    check_section(cam_cfg, f"--fov {' '.join(f'{v:g}' for v in args.fov)}: " if args.fov else "")
    det_cfg = DetectorConfig(thread_spinning=not args.no_spinning)
    if args.tile_input:
        det_cfg = replace(det_cfg, tile_input_size=parse_size(args.tile_input, "--tile-input"))
        check_section(det_cfg, f"--tile-input {args.tile_input}: ")
    # the outputs are checked before any work: a folder, a read-only place, an image type OpenCV cannot write
    if args.out:
        writable_target(args.out, "--out")
    if args.overlay:
        writable_target(args.overlay, "--overlay")
        if not cv2.haveImageWriter(args.overlay if Path(args.overlay).suffix else args.overlay + ".png"):
            raise InputError(f"--overlay {args.overlay}: OpenCV cannot write that image type (use .png or .jpg)")
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # FFmpeg's own chatter about bad frames
    frames, described, src = frames_of(args)  # a bad input fails before the model loads
    try:
        det_cfg = backend_config(args, det_cfg)
        estimator = PoseEstimator(args.model, det_cfg)
    except BaseException:
        if src is not None:
            src.close()
        raise
    strategy = make_strategy(args.strategy, estimator, det_cfg)
    cameras: dict[tuple[int, int], EquirectCamera] = {}
    records = []
    last: tuple | None = None
    quiet = args.json
    try:
        for frame in frames:
            size = (frame.image.shape[1], frame.image.shape[0])
            if size not in cameras:
                cameras[size] = EquirectCamera.for_frame(size[0], size[1], cam_cfg)
            result = strategy.detect(frame.image, cameras[size])
            records.append(frame_record(frame, result))
            last = (frame, result)
            if not quiet and args.out is None:
                print_frame(frame, result, details=args.input is None or (src is not None and src.frame_count == 1))
            if args.max_frames is not None and len(records) >= args.max_frames:
                break
    finally:
        if src is not None:
            src.close()
    if not records:
        raise InputError(f"{described}: no frame was processed")
    doc = {
        "input": described,
        "strategy": args.strategy,
        "model": str(estimator.model_path),
        "backend": estimator.describe(),
        "frames_processed": len(records),
        "frames_skipped": 0 if src is None else src.skipped,
        "frames": records,
    }
    if args.overlay and last is not None:
        try:
            ok, buf = cv2.imencode(Path(args.overlay).suffix or ".png", draw_detections(last[0].image, last[1]))
        except cv2.error:
            ok = False
        if not ok:
            raise InputError(f"--overlay {args.overlay}: cannot encode an image with that suffix")
        atomic_write_bytes(args.overlay, buf.tobytes())
    if args.out:
        atomic_write_json(args.out, doc)
    if args.json:
        print_json(doc if not args.out else {k: v for k, v in doc.items() if k != "frames"} | {"out": args.out})
    else:
        people = sum(len(r["detections"]) for r in records)
        print(f"{described}: {len(records)} frame(s), {people} detection(s), {doc['frames_skipped']} bad frame(s) skipped [{args.strategy}]")
        if args.out:
            print(f"detections written to {os.path.abspath(args.out)}")
        if args.overlay:
            print(f"overlay written to {os.path.abspath(args.overlay)}")
    return 0


def frame_record(frame: Frame, result: DetectionResult) -> dict:
    return {
        "frame": frame.index,
        "t": round(frame.t, 4),
        "image_size": list(result.image_size),
        "timing_ms": {k: round(v, 3) for k, v in result.timing_ms.items()},
        "regions": [[round(float(b), 1) for b in r] for r in result.regions],
        "detections": [d.to_json() for d in result.detections],
    }


def print_frame(frame: Frame, result: DetectionResult, details: bool) -> None:
    ms = result.timing_ms.get("total", 0.0)
    n = len(result.detections)
    print(f"frame {frame.index} (t={frame.t:.2f} s): {n} {'person' if n == 1 else 'people'}, {ms:.1f} ms")
    if not details:
        return
    for i, d in enumerate(result.detections):
        pos = "no ground position (no ankle)" if d.x is None else f"x={d.x:+.2f} y={d.y:+.2f} m"
        h = "" if d.height is None else f", neck {d.height:.2f} m high"
        neck = "no neck" if d.neck is None else f"neck ({d.neck[0]:.0f}, {d.neck[1]:.0f})"
        print(f"  #{i}: bearing {d.bearing_deg:+7.2f} deg, {pos}{h}, {neck}, score {d.skeleton.score:.2f} [{d.skeleton.source}]")
