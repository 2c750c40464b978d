"""demoreel: record, clean, retarget and replay human arm demonstrations.

The library lives in the packages ``schemas``, ``recorder``, ``pipeline`` and ``replay``; this
package holds what they share: the CLI entry point, the error type and the version.
"""

from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("demoreel")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"
