"""The ground floor: message definitions, codecs, MCAP files, the output policy, errors.

Every other package imports from here; nothing here imports them.

- ``msg/`` the ``demoreel_msgs`` ``.msg`` files, the one source of truth for demoreel's types
- :mod:`~demoreel.schemas.registry` the type registry: standard ROS 2 types from rosbags' type
  store plus ``demoreel_msgs``, with their definition texts
- :mod:`~demoreel.schemas.codec` CDR encoding and decoding, fixed-layout types in bulk
- :mod:`~demoreel.schemas.arrays` take data as arrays: skeleton frames, stamped poses
- :mod:`~demoreel.schemas.layouts` body-tracker joint layouts (Kinect v2)
- :mod:`~demoreel.schemas.reader` reading MCAP files, CRCs checked and sizes bounded
- :mod:`~demoreel.schemas.writer` :class:`~demoreel.schemas.writer.McapWriter`, crash-safe
- :mod:`~demoreel.schemas.take` a take file: :func:`~demoreel.schemas.take.read_take`,
  :func:`~demoreel.schemas.take.write_take`
- :mod:`~demoreel.schemas.atomic` temporary names and atomic renames
- :mod:`~demoreel.schemas.outputs` where a command may write: one policy for every output
- :mod:`~demoreel.schemas.errors` :class:`~demoreel.schemas.errors.InputError`, the one error
  bad input raises
- :mod:`~demoreel.schemas.version` the package's version
- :mod:`~demoreel.schemas.threads` one thread for the numeric libraries' pools
"""

__all__ = [
    "arrays",
    "atomic",
    "codec",
    "errors",
    "layouts",
    "outputs",
    "reader",
    "registry",
    "take",
    "threads",
    "version",
    "writer",
]
