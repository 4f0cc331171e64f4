"""The 3D view: the viser scene (robot, tracks, skeletons, ground truth), its recordings, and the
viser client and WebSocket served from the app's own origin."""
