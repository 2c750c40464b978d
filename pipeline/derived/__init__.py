"""A derived file, ``NAME.derived.mcap``: everything the batch stages made of one take
(:class:`~demoreel.pipeline.contents.Derived`, the arrays), as a file.

The modules, from the arrays to the file:

- :mod:`~demoreel.pipeline.derived.topics` the channel names and the metadata record
- :mod:`~demoreel.pipeline.derived.codec` one CDR encoder and decoder per message type, bulk
  numpy decoding where every message shares a layout
- :mod:`~demoreel.pipeline.derived.checks` :func:`check_derived`: the arrays fit together
- :mod:`~demoreel.pipeline.derived.file` :func:`read_derived`, :func:`write_derived` and the
  cheap partial reads
- :mod:`~demoreel.pipeline.derived.provenance` which take bytes, config and code made a file
"""

from demoreel.pipeline.derived.checks import check_derived
from demoreel.pipeline.derived.file import (
    decoding,
    derived_path_for,
    read_derived,
    read_plan_status,
    read_provenance,
    write_derived,
)
from demoreel.pipeline.derived.provenance import code_version, is_up_to_date, provenance, provenance_config
from demoreel.pipeline.derived.topics import (
    CARTESIAN_MODEL_TOPIC,
    HISTOGRAMS_TOPIC,
    IK_STATUS_TOPIC,
    JOINT_STATES_TOPIC,
    MODEL_TOPIC,
    PATH_SUFFIX,
    PLAN_PREFIX,
    POSE_TOPIC,
    PROVENANCE,
    STATUS_SUFFIX,
    WINDOWS_TOPIC,
)

__all__ = [
    "CARTESIAN_MODEL_TOPIC",
    "HISTOGRAMS_TOPIC",
    "IK_STATUS_TOPIC",
    "JOINT_STATES_TOPIC",
    "MODEL_TOPIC",
    "PATH_SUFFIX",
    "PLAN_PREFIX",
    "POSE_TOPIC",
    "PROVENANCE",
    "STATUS_SUFFIX",
    "WINDOWS_TOPIC",
    "check_derived",
    "code_version",
    "decoding",
    "derived_path_for",
    "is_up_to_date",
    "provenance",
    "provenance_config",
    "read_derived",
    "read_plan_status",
    "read_provenance",
    "write_derived",
]
