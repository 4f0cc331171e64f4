"""people_msgs/msg/People and Person (the messages ROS 2 social navigation layers read),
registered with a rosbags type store from their .msg definitions (package people_msgs of
wg-perception/people; not in rosbags' standard stores).
"""
from __future__ import annotations

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

PERSON_MSG = """\
string name
geometry_msgs/Point position
geometry_msgs/Point velocity
float64 reliability
string[] tagnames
string[] tags
"""
PEOPLE_MSG = """\
std_msgs/Header header
people_msgs/Person[] people
"""
PERSON = "people_msgs/msg/Person"
PEOPLE = "people_msgs/msg/People"


def register_people_msgs(typestore: Typestore) -> Typestore:
    """Add Person and People to `typestore` (in place; registering twice is harmless)."""
    types = {}
    types.update(get_types_from_msg(PERSON_MSG, PERSON))
    types.update(get_types_from_msg(PEOPLE_MSG, PEOPLE))
    typestore.register(types)
    return typestore


def ros2_typestore() -> Typestore:
    """A fresh ROS 2 Humble type store with people_msgs added: every type panotrack writes."""
    return register_people_msgs(get_typestore(Stores.ROS2_HUMBLE))
