"""Type registry: standard ROS 2 types plus ``demoreel_msgs`` from the ``.msg`` files.

Every MCAP channel demoreel writes carries the complete definition text of its type, with each
dependency as a ``MSG: pkg/Type`` section, so any ROS 2 reader decodes the file without this
package.
"""

from __future__ import annotations

import functools
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

PACKAGE = "demoreel_msgs"
MSG_DIR = Path(__file__).parent / "msg"
SEPARATOR = "=" * 80

# Channel name -> message type: the file contract (docs/formats/take.md, docs/formats/derived.md).
SKELETON = "demoreel_msgs/msg/SkeletonFrame"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
JOINT_STATE = "sensor_msgs/msg/JointState"
JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
WINDOW_STATS = "demoreel_msgs/msg/WindowStats"
HISTOGRAM_SET = "demoreel_msgs/msg/HistogramSet"
IK_STATUS = "demoreel_msgs/msg/IkStatus"
DMP_MODEL = "demoreel_msgs/msg/DmpModel"
DMP_PLAN_STATUS = "demoreel_msgs/msg/DmpPlanStatus"
PATH = "nav_msgs/msg/Path"
PROMP = "demoreel_msgs/msg/ProMP"
TASK_TAKE = "demoreel_msgs/msg/TaskTake"
TASK_PLAN_BAND = "demoreel_msgs/msg/TaskPlanBand"


def own_msg_texts() -> dict[str, str]:
    """Definition texts of ``demoreel_msgs``, keyed by full type name, read from ``msg/``."""
    return {f"{PACKAGE}/msg/{path.stem}": path.read_text() for path in sorted(MSG_DIR.glob("*.msg"))}


@functools.cache
def typestore() -> Typestore:
    """The ROS 2 Humble type store with every ``demoreel_msgs`` type registered."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for name, text in own_msg_texts().items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def _short(typename: str) -> str:
    """``pkg/msg/Type`` -> ``pkg/Type``, the spelling of ``MSG:`` section headers."""
    pkg, _, name = typename.split("/")
    return f"{pkg}/{name}"


@functools.cache
def definition(typename: str) -> str:
    """Complete ``ros2msg`` definition text of ``typename``, dependencies included.

    Own types keep their ``.msg`` text verbatim (comments are documentation for readers of the
    file); standard types use the text rosbags generates.
    """
    own = {_short(k): v for k, v in own_msg_texts().items()}
    text, _ = typestore().generate_msgdef(typename, ros_version=2)
    sections = text.split(SEPARATOR + "\n")
    out = [own.get(_short(typename), sections[0])]
    for section in sections[1:]:
        header, _, body = section.partition("\n")
        name = header.removeprefix("MSG: ").strip()
        out.append(f"{header}\n{own.get(name, body)}")
    return (SEPARATOR + "\n").join(s if s.endswith("\n") else s + "\n" for s in out)


def same_definition(text: str, typename: str) -> bool:
    """Whether a file's definition ``text`` of ``typename`` declares this version's fields:
    the same text once comments, blank lines and spacing are left out (comments document the
    file for its readers; only the declarations decide how its messages decode)."""
    return _declarations(text) == _declarations(definition(typename))


def _declarations(text: str) -> tuple[str, ...]:
    lines = (line.split("#", 1)[0].split() for line in text.splitlines())
    return tuple(" ".join(words) for words in lines if words)
