"""Detection half of the pipeline: which parts of a panorama the pose model sees (strategies), the
model itself (pose, model_store), the paper's duplicate merge, and what the camera model makes of
each skeleton (describe); draw renders a DetectionResult for `panotrack detect --overlay`."""
