"""panotrack's tracker as a library: people in 360° equirectangular video, tracked on the ground
around a robot, after *People Tracking in Panoramic Video for Guiding Robots* (Bacchin, Berno,
Menegatti, Pretto). No web, no global state; `app/` composes it.

Open a video, run the pipeline, read the tracks:

    >>> from pipeline.io.sources import open_source
    >>> from pipeline.io.tracks_jsonl import TracksWriter, read_tracks, run_video
    >>> from pipeline.runner import TrackingPipeline
    >>> pipeline = TrackingPipeline(strategy_name="roi")  # detection: "full", "tiles" or "roi"
    >>> with open_source(video) as source, TracksWriter("tracks.jsonl") as out:
    ...     frames = run_video(pipeline, source, out.write, max_frames=30)
    >>> log = read_tracks("tracks.jsonl")  # one FrameResult per frame (DESIGN.md contract)
    >>> last = log.frames[frames - 1]
    >>> target = next(t for t in last.tracks if t.id == last.target_id)
    >>> target.is_target and 0.0 < (target.x ** 2 + target.y ** 2) ** 0.5 < 15.0  # metres, robot frame
    True

`pipeline.process(image, index, t)` is the same step for one frame (a live camera, a bag).
The parts, in the order a frame meets them:

    io/          frame sources (files, cameras, streams); the tracks JSONL and annotation contracts
    detection/   strategies (FULL, TILES, ROI) -> pose model -> duplicate merge -> camera model
    tracking/    UKF per person + GNN association, ground frame and ego-motion, target and re-id
    runner.py    TrackingPipeline: the one place those stages are composed
    scoring/     the paper's M1/M2/M3 and MOT metrics against annotations
    baselines/   the MPLT-style system the paper compares with
    scenes/      demo data: rendered scenes with exact ground truth, the observation simulator
    camera.py, wrap.py, config.py, types.py, errors.py: the shared geometry, values and errors
"""
