"""Sources of takes: every way a take file comes to be.

- :mod:`~demoreel.recorder.synthetic` the synthetic demonstrator: Kinect v2 takes of the
  thesis's two demonstrations, with their ground truth
- :mod:`~demoreel.recorder.importers` files of other recorders (Kinect CSV, NTU RGB+D)
- :mod:`~demoreel.recorder.live` live recording over UDP, and a real-time sender
- :mod:`~demoreel.recorder.recover` a proper take from what a killed writer left
- :mod:`~demoreel.recorder.info` what is in a take or derived file
"""

__all__ = ["importers", "info", "live", "recover", "synthetic"]
