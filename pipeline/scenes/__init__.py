"""Synthetic 360 deg scenes with real person pixels and exact 3D ground truth.

script.py   scene description (people's walks, robot motion) and per-frame ground truth
suite.py    the named scene suite (SUITE, get_scene, DEFAULT_SCENE)
sim.py      observation-level simulator: noisy keypoint detections, no rendering
occlusion.py who hides whom (bearing overlap)
people.py   cut-outs of real people from the provisioned sample photos (cached)
background.py procedural floor/walls/clutter panoramas
render.py   billboard ray casting into the panorama
video.py    mp4 + annotation + odometry writing; cache.py: ensure_scene
"""
