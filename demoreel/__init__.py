"""demoreel: record, clean, retarget and replay human arm demonstrations.

One installed namespace: ``demoreel.schemas`` (message definitions, codecs, MCAP files, errors),
``demoreel.recorder`` (sources -> takes), ``demoreel.pipeline`` (batch stages -> derived files)
and ``demoreel.replay`` (Rerun, inspection). This package itself holds the version, the
``demoreel`` command (:mod:`demoreel.cli`) and the demo (:mod:`demoreel.cli.demo`): the top floor,
which nothing below imports.
"""

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

try:
    __version__ = _version("demoreel")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"
