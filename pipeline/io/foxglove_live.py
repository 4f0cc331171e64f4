"""A live Foxglove WebSocket server (foxglove-sdk) fed with FrameResults from a bounded queue.

`FoxglovePublisher(host, port)` starts foxglove-sdk's server in its own Context (no global
state; clients connect with the `foxglove.sdk.v1` subprotocol) and advertises four channels:

    /panotrack/scene        foxglove.SceneUpdate       people, skeletons, the robot (base_link)
    /tf                     foxglove.FrameTransforms   odom -> base_link, base_link -> camera
    /panotrack/image        foxglove.CompressedImage   the panorama, scaled to image_width
    /panotrack/annotations  foxglove.ImageAnnotations  2D overlays on that image

Contents: foxglove_scene.py. The caller never waits: `publish(result, image, stamp_ns)` puts the
frame in a queue of `queue_size` (1-2) and returns; when it is full the oldest frame is dropped
and counted. The publisher's thread converts and logs every frame's scene and transforms; the
panorama and its annotations (same stamp, so the Image panel pairs them) go at most `image_hz`
times a second and only while a client subscribes (JPEG encoding is the one real cost: on a
2-core robot every frame's image took ~10 % of the tracker's frame time, as the web viewer's
4 Hz panorama pacing already assumes). The thread runs at the lowest CPU priority (nice 19), so
on a busy robot it takes the cores' idle moments, not the tracker's time.
The image passed to publish() is read later, on the publisher thread: do not modify it after.

foxglove-sdk's server cannot check a token: it must only listen on loopback when the rest of
the server needs one (app/server/robot/robot_outputs.py refuses anything else).
"""
from __future__ import annotations

import threading

import numpy as np

from ..camera import EquirectCamera
from ..config import CameraConfig
from ..errors import InputError
from ..types import FrameResult
from . import foxglove_scene as fs
from .background import LatestQueue, lowest_priority

TOPICS = {"scene": "/panotrack/scene", "tf": "/tf", "image": "/panotrack/image", "annotations": "/panotrack/annotations"}
DEFAULT_IMAGE_WIDTH = 960
DEFAULT_JPEG_QUALITY = 75


class FoxglovePublisher:
    def __init__(self, host: str = "127.0.0.1", port: int = 8765, *, camera: CameraConfig = CameraConfig(),
                 image_width: int | None = DEFAULT_IMAGE_WIDTH, jpeg_quality: int = DEFAULT_JPEG_QUALITY,
                 queue_size: int = 2, image_hz: float = 5.0, name: str = "panotrack"):
        import foxglove
        from foxglove.channels import (CompressedImageChannel, FrameTransformsChannel, ImageAnnotationsChannel,
                                       SceneUpdateChannel)

        if not 1 <= queue_size <= 2:
            raise InputError(f"foxglove queue size must be 1 or 2, not {queue_size}")
        self.camera_config = camera
        self.image_width = image_width
        self.quality = int(jpeg_quality)
        self.image_period_ns = int(1e9 / image_hz) if image_hz > 0 else 0
        self._last_image_ns: int | None = None
        self.counts = {"queued": 0, "published": 0, "dropped_queue": 0, "images": 0, "errors": 0}
        self.last_error: str | None = None
        self._camera: EquirectCamera | None = None
        self._queue = LatestQueue(queue_size)
        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(name=name, host=host, port=int(port), context=self.context)
        except Exception as exc:  # the SDK raises its own error for a taken port or a bad address
            raise InputError(f"--foxglove-port {port}: cannot start the Foxglove server on {host} ({exc})") from None
        ctx = self.context
        self.channels = {
            "scene": SceneUpdateChannel(TOPICS["scene"], context=ctx),
            "tf": FrameTransformsChannel(TOPICS["tf"], context=ctx),
            "image": CompressedImageChannel(TOPICS["image"], context=ctx),
            "annotations": ImageAnnotationsChannel(TOPICS["annotations"], context=ctx),
        }
        self._thread = threading.Thread(target=self._run, name="foxglove-publisher", daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        return int(self.server.port)

    # -- the caller's side ----------------------------------------------------------------------
    def publish(self, result: FrameResult, image: np.ndarray | None, stamp_ns: int) -> None:
        """Queue one frame; never blocks (a full queue drops its oldest frame)."""
        self.counts["dropped_queue"] += self._queue.put((result, image, int(stamp_ns)))
        self.counts["queued"] += 1

    def stats(self) -> dict:
        return {**self.counts, "port": self.port, "last_error": self.last_error}

    def close(self, timeout: float = 5.0) -> None:
        self._queue.stop()  # the thread sends what is queued, then ends
        self._thread.join(timeout)
        for ch in self.channels.values():
            ch.close()
        self.server.stop()

    def __enter__(self) -> "FoxglovePublisher":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- the publisher thread -------------------------------------------------------------------
    def _camera_for(self, size) -> EquirectCamera:
        if self._camera is None or (self._camera.width, self._camera.height) != tuple(size):
            self._camera = EquirectCamera.for_frame(int(size[0]), int(size[1]), self.camera_config)
        return self._camera

    def _run(self) -> None:
        lowest_priority()
        while True:
            item = self._queue.get()
            if item is None:  # stopped, and every queued frame sent
                return
            result, image, stamp = item
            try:
                self._send(result, image, stamp)
                self.counts["published"] += 1
            except Exception as exc:  # a bad frame must not end the thread; it is counted and shown
                self.counts["errors"] += 1
                self.last_error = f"{type(exc).__name__}: {exc}"

    def _send(self, result: FrameResult, image: np.ndarray | None, stamp: int) -> None:
        ch = self.channels
        camera = self._camera_for(result.image_size)
        ch["scene"].log(fs.scene_update(result, stamp, camera), log_time=stamp)
        ch["tf"].log(fs.frame_transforms(result, stamp, camera.height_m), log_time=stamp)
        due = self._last_image_ns is None or not (0 <= stamp - self._last_image_ns < self.image_period_ns)
        if image is not None and due and (ch["image"].has_sinks() or ch["annotations"].has_sinks()):
            self._last_image_ns = stamp
            shown = fs.scaled(image, self.image_width)
            if ch["image"].has_sinks():
                ch["image"].log(fs.compressed_image(shown, stamp, self.quality), log_time=stamp)
                self.counts["images"] += 1
            ch["annotations"].log(fs.image_annotations(result, stamp, shown.shape[1]), log_time=stamp)
