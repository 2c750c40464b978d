"""The files a report embeds: plotly.js's official cartesian partial bundle (vendored, MIT; see
``assets/README.md``), the page's style sheet ``assets/report.css`` and its script
``assets/report.js``, read once and made safe for inline tags.
"""

from __future__ import annotations

import functools
from pathlib import Path

ASSETS = Path(__file__).parent / "assets"


# plotly.js's official "cartesian" partial bundle (scatter, bar, histogram, box, heatmap, ...),
# the same plotly.js version the pinned plotly package ships (assets/README.md says why).
PLOTLY_BUNDLE = ASSETS / "plotly-cartesian.min.js"


@functools.cache
def plotly_js() -> str:
    """The plotly.js bundle every report embeds, ready for an inline script."""
    return _script_text(PLOTLY_BUNDLE.read_text(encoding="utf-8"))


def plotly_js_version() -> str:
    """The version in the bundle's header, e.g. ``4.1.1``."""
    with open(PLOTLY_BUNDLE, encoding="utf-8") as f:  # its first line, not the 1.5 MB
        head = f.read(200)
    return head.split(" v", 1)[1].split()[0]


def _script_text(js: str) -> str:
    # an inline script ends at the first "</script": never let the text contain one
    return js.replace("</script", "<\\/script")


@functools.cache
def css() -> str:
    """The page's style sheet."""
    return (ASSETS / "report.css").read_text(encoding="utf-8")


@functools.cache
def page_script() -> str:
    """The page's own script: unpacks and draws the figures, sorts the archive table."""
    return _script_text((ASSETS / "report.js").read_text(encoding="utf-8"))
