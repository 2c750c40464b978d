"""The package's version, where every layer can read it (a file's writer names it)."""

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

try:
    __version__ = _version("demoreel")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0.0.0+unknown"
