"""panotrack's tracker as a library (`panotrack.pipeline`): people in 360° equirectangular video,
tracked on the ground around a robot, after *People Tracking in Panoramic Video for Guiding
Robots* (Bacchin, Berno, Menegatti, Pretto). No web, no global state; `panotrack.app` composes
it. The package `panotrack` is the front door (its docstring runs the example).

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
