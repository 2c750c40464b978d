"""demoreel: record, clean, retarget and replay human arm demonstrations.

One installed namespace, in layers from the ground floor up:

- :mod:`demoreel.schemas` message definitions, codecs, MCAP files, the output policy, errors
- :mod:`demoreel.recorder` sources -> takes (synthetic, importers, live UDP, recovery)
- :mod:`demoreel.pipeline` batch stages -> derived files (cleaning, IK, DMP), archives
- :mod:`demoreel.replay` Rerun recordings, frame-by-frame inspection, HTML reports
- :mod:`demoreel.cli` the ``demoreel`` command and the demo: the top floor

Each layer imports only the layers below it (``lint-imports`` checks the contracts in
``pyproject.toml``).
"""

from demoreel.schemas.version import __version__

__all__ = ["__version__"]
