"""The channels of a task file, ``NAME.task.mcap``, and its metadata record.

- ``/task/model``              ``demoreel_msgs/msg/ProMP``, the learned distribution (one message)
- ``/task/takes``              ``demoreel_msgs/msg/TaskTake``, one message per take, with its verdict
- ``/task/plan/NAME``          ``trajectory_msgs/msg/JointTrajectory``, a plan's conditioned mean
- ``/task/plan/NAME/band``     ``demoreel_msgs/msg/TaskPlanBand``, its band and what it was conditioned on
- ``/task/plan/NAME/path``     ``nav_msgs/msg/Path``, its endpoint by forward kinematics
- ``/task/plan/NAME/status``   ``demoreel_msgs/msg/DmpPlanStatus``, its query and outcome

Metadata ``provenance``: ``config`` (the stage config the takes were processed with, canonical
JSON), ``config_sha256``, ``task_config`` (the ``[task]`` section, JSON), ``code_version``,
``label``, ``takes`` (JSON: each take's path, sha256 and derived file), ``made_at``.
"""

from demoreel.schemas.outputs import TASK_MODEL_TOPIC

MODEL_TOPIC = TASK_MODEL_TOPIC  # "/task/model": what makes an MCAP file a task file
TAKES_TOPIC = "/task/takes"
PLAN_PREFIX = "/task/plan/"
BAND_SUFFIX = "/band"
PATH_SUFFIX = "/path"
STATUS_SUFFIX = "/status"
PROVENANCE = "provenance"
SUFFIX = ".task.mcap"  # a task file's name: archives tell it from a take by it
