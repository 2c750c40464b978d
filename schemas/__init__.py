"""Message definitions of demoreel (``demoreel_msgs``), their registry and codec.

The ``.msg`` files in ``schemas/msg`` are the single source of truth for demoreel's own types;
standard ROS 2 types come from rosbags' type store.
"""
