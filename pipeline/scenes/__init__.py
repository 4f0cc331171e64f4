"""Synthetic 360 deg scenes with real person pixels and exact 3D ground truth (docs/scenes.md).

script.py     scene description (walks, robot motion) and the per-frame ground truth
suite.py      the named scene suite: SUITE, get_scene, DEFAULT_SCENE
observation_sim.py  observation-level simulator: noisy COCO-17 detections, no rendering
occlusion.py  who hides whom (bearing overlap)
people.py     cut-outs of real people from the provisioned sample photo (cached), variants,
              seated versions, Looks (which cut-out a person's view and posture get)
video_people.py  side- and back-view cut-outs from OpenCV's vtest.avi (cached)
sample_video.py  provisioning vtest.avi into the cache (`panotrack model fetch`)
textures.py   procedural textures; background.py: the world ray-cast into the panorama
render.py     people as billboards ray-cast into the panorama; SceneRenderer
video.py      mp4 + annotation + odometry files; cache.py: ensure_scene
photo_panoramas.py  panoramas made from the sample photos (`panotrack detect`'s default input)
"""
