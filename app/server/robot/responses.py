"""The JSON of the robot routes (robot_api.py), as response models (api_models.py): the live
outputs and their counters, as each publisher counts them (pipeline/io/foxglove_live.py,
pipeline/io/rosbridge.py), told apart by `kind`."""
from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from panotrack.app.server.api_models import Closed


class FoxgloveOutput(Closed):
    kind: Literal["foxglove"]
    url: str
    queued: int
    published: int
    dropped_queue: int
    images: int
    errors: int
    port: int
    last_error: str | None


class RosbridgeOutput(Closed):
    kind: Literal["rosbridge"]
    url: str
    queued: int
    published: int
    dropped_queue: int
    dropped_disconnected: int
    dropped_slow: int
    connects: int
    disconnects: int
    errors: int
    connected: bool
    last_error: str | None


class RobotOutputs(Closed):
    outputs: list[Annotated[FoxgloveOutput | RosbridgeOutput, Field(discriminator="kind")]]
