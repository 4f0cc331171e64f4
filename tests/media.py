"""Small media files for source / CLI tests, written on the fly."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np


def numbered_frame(i: int, size=(64, 32)) -> np.ndarray:
    img = np.full((size[1], size[0], 3), (i * 10) % 250, np.uint8)
    cv2.putText(img, str(i), (4, size[1] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2)
    return img


def write_mjpg_avi(path: Path, frames: list[np.ndarray], fps: float = 10.0) -> Path:
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    assert writer.isOpened()
    for f in frames:
        writer.write(f)
    writer.release()
    return path


def corrupt_jpeg_frame(path: Path, which: int) -> Path:
    """Zero the whole `which`-th JPEG inside an MJPG AVI, keeping the container intact: that
    frame no longer decodes (damage to a header alone is often concealed by the decoder)."""
    data = bytearray(path.read_bytes())
    starts = [i for i in range(len(data) - 1) if data[i] == 0xFF and data[i + 1] == 0xD8]
    k = starts[which]
    end = data.index(b"\xff\xd9", k) + 2  # its end-of-image marker
    data[k:end] = b"\x00" * (end - k)
    path.write_bytes(bytes(data))
    return path


def truncate(path: Path, fraction: float = 0.5) -> Path:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])
    return path
