"""Files from other recorders -> takes.

- :mod:`~demoreel.recorder.importers.formats` the format guess and the one write path of
  every importer (:func:`import_take`)
- :mod:`~demoreel.recorder.importers.kinect_csv` the CSV the thesis's modified BodyBasics
  recorder saved
- :mod:`~demoreel.recorder.importers.ntu` NTU RGB+D ``.skeleton`` text files
- :mod:`~demoreel.recorder.importers.bvh` BVH motion capture: hierarchy, forward kinematics,
  the joint maps
"""

from demoreel.recorder.importers.formats import FORMATS, guess_format, import_take, read_frames
from demoreel.recorder.importers.kinect_csv import read_kinect_csv
from demoreel.recorder.importers.ntu import read_ntu

__all__ = ["FORMATS", "guess_format", "import_take", "read_frames", "read_kinect_csv", "read_ntu"]
