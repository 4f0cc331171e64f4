"""The Foxglove layout for panotrack's topics, built with foxglove-sdk's layout classes.

One layout serves the live server (`serve --foxglove-port`: /panotrack/scene SceneUpdate,
/panotrack/image + /panotrack/annotations) and the output bags (`--out-bag`, the session's
ROS 2 bag export: /panotrack/markers MarkerArray, /panotrack/people PoseArray, /panotrack/image
with the overlays drawn in): a 3D panel following `base_link` with a ground grid, the panorama
with its 2D annotations, and the target's position as raw messages. Topics a source does not
have are simply empty.

The committed file docs/foxglove/panotrack_layout.json is this module's output (a test keeps
them equal); write it again with

    python -m panotrack.pipeline.io.foxglove_layout > docs/foxglove/panotrack_layout.json
"""
from __future__ import annotations

import json

from .foxglove_live import TOPICS
from .ros_messages import ROBOT_FRAME, RosTopics


def layout():
    import foxglove.layouts as fl

    ros = RosTopics()
    three_d = fl.ThreeDeePanel(title="people around the robot", config=fl.ThreeDeeConfig(
        follow_tf=ROBOT_FRAME, follow_mode="follow-pose",
        layers={"grid": fl.BaseRendererGridLayerSettings(frame_id=ROBOT_FRAME, size=20.0, divisions=20.0)},
        topics={TOPICS["scene"]: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                ros.markers.name: fl.BaseRendererRosMarkerTopicSettings(visible=True),
                ros.people.name: fl.BaseRendererPosesTopicSettings(visible=True)}))
    image = fl.ImagePanel(title="panorama", config=fl.ImageConfig(image_mode=fl.ImageModeConfig(
        image_topic=TOPICS["image"], annotations={TOPICS["annotations"]: fl.ImageAnnotationSettings(visible=True)})))
    target = fl.RawMessagesPanel(title="target (base_link)", config=fl.RawMessagesConfig(topic_path=f"{ros.target.name}.point"))
    return fl.Layout(content=fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=3, content=fl.SplitContainer(direction="row", items=[
            fl.SplitItem(proportion=1, content=three_d), fl.SplitItem(proportion=1, content=image)])),
        fl.SplitItem(proportion=1, content=target)]))


def layout_json() -> str:
    """The layout as indented JSON (what the committed file holds)."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + "\n"


if __name__ == "__main__":  # pragma: no cover
    print(layout_json(), end="")
