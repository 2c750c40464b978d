"""The archive page's figure: the distributions across takes of every number a threshold checks."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from demoreel.replay.report.figures import parts
from demoreel.replay.report.figures.parts import Figure, values
from demoreel.replay.report.take import TakeReport


def archive_distributions(reports: Sequence[TakeReport]) -> Figure | None:
    """Distributions across the takes of an archive of every number a threshold rule checks
    (:data:`demoreel.replay.report.checks.RULES`), the threshold dashed: how many takes are past it."""
    read = [r for r in reports if r.summary is not None and r.checks]
    if not read:
        return None
    # a check by its label, from the first take that has it (a task's applies to its takes only)
    first = list({c.label: c for rep in reversed(read) for c in rep.checks}.values())
    order = {c.label: i for rep in read for i, c in enumerate(rep.checks)}
    first.sort(key=lambda c: order[c.label])
    cols, n_rows = 3, -(-len(first) // 3)
    gap_x, gap_y = 0.07, 0.5 / n_rows
    w, h = (1 - gap_x * (cols - 1)) / cols, (1 - gap_y * (n_rows - 1)) / n_rows
    layout: dict = {"annotations": [], "shapes": []}
    data = []
    for i, check in enumerate(first):
        r, c = divmod(i, cols)
        sfx = "" if i == 0 else str(i + 1)
        left, top = c * (w + gap_x), 1 - r * (h + gap_y)
        scale, unit = (100.0, "cm") if check.unit == "m" else (1.0, check.unit)
        layout[f"xaxis{sfx}"] = {"domain": [left, left + w], "anchor": f"y{sfx}"}
        layout[f"yaxis{sfx}"] = {
            "domain": [top - h, top],
            "anchor": f"x{sfx}",
            "title": {"text": "takes" if c == 0 else ""},
        }
        layout["annotations"].append(
            parts.label(check.label + (f" ({unit})" if unit else ""), left + w / 2, top, "center")
        )
        found = [next((x.value for x in rep.checks if x.label == check.label), None) for rep in read]
        v = np.array([x for x in found if x is not None], np.float64) * scale
        data.append(
            {
                "type": "histogram",
                "x": values(v, 5),
                "name": check.label,
                "marker": {"color": "#1f77b4"},
                "xaxis": f"x{sfx}",
                "yaxis": f"y{sfx}",
                "showlegend": False,
                "hovertemplate": "%{y} takes at %{x}<extra></extra>",
            }
        )
        x0 = check.threshold * scale
        layout["shapes"].append(
            {
                "type": "line",
                "xref": f"x{sfx}",
                "x0": x0,
                "x1": x0,
                "yref": f"y{sfx} domain",
                "y0": 0,
                "y1": 1,
                "line": {"color": "#d62728", "dash": "dash", "width": 1},
            }
        )
    height = n_rows * 210 + 60
    layout.update({"height": height, "margin": {"l": 60, "r": 20, "t": 40, "b": 30}, "bargap": 0.05})
    title = f"Across the {len(read)} takes read: every number a [report] threshold checks (dashed red: the threshold)"
    return Figure("distributions", title, {"data": data, "layout": layout}, height)
