"""The channels of a derived file, ``NAME.derived.mcap``, and its metadata record.

- ``/clean/windows``    ``demoreel_msgs/msg/WindowStats``, one per window
- ``/clean/pose``       ``geometry_msgs/msg/PoseStamped`` frame ``base``, one per window with a pose
- ``/clean/histograms`` ``demoreel_msgs/msg/HistogramSet``, one message over the take's windows
- ``/ik/joint_states``  ``sensor_msgs/msg/JointState``, one per IK'd pose (when IK ran)
- ``/ik/status``        ``demoreel_msgs/msg/IkStatus``, one per IK'd pose (when IK ran)
- ``/dmp/model``        ``demoreel_msgs/msg/DmpModel``, the joint-space DMP (when the DMP stage ran)
- ``/dmp/model/cartesian`` ``demoreel_msgs/msg/DmpModel``, the endpoint's DMP (the ``cartesian`` mode)
- ``/dmp/plan/NAME``    ``trajectory_msgs/msg/JointTrajectory``, one message per plan
- ``/dmp/plan/NAME/path`` ``nav_msgs/msg/Path``, the plan's endpoint by forward kinematics
- ``/dmp/plan/NAME/status`` ``demoreel_msgs/msg/DmpPlanStatus``, its query and outcome

Metadata ``provenance``: ``config`` (the full stage config, canonical JSON), ``config_sha256``,
``code_version``, ``input`` (the take's file name), ``input_sha256``, ``made_at`` (ISO 8601 UTC).
"""

WINDOWS_TOPIC = "/clean/windows"
POSE_TOPIC = "/clean/pose"
HISTOGRAMS_TOPIC = "/clean/histograms"
JOINT_STATES_TOPIC = "/ik/joint_states"
IK_STATUS_TOPIC = "/ik/status"
PLAN_PREFIX = "/dmp/plan/"
PATH_SUFFIX = "/path"
STATUS_SUFFIX = "/status"
MODEL_TOPIC = "/dmp/model"
CARTESIAN_MODEL_TOPIC = "/dmp/model/cartesian"
PROVENANCE = "provenance"
