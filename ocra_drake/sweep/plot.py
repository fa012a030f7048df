"""The study's plot: one figure of the runs against one parameter."""

from __future__ import annotations

import math
from pathlib import Path


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def plot_study(
    rows: list[dict],
    parameters,
    figure: str,
    path: str | Path,
    *,
    x: str = "",
    title: str = "",
) -> None:
    """Writes a PNG of ``figure`` against the parameter ``x``.

    One series per combination of the other parameters (a line through a
    grid's points, dots for random draws); an x spanning a decade or more
    is drawn on a log axis; runs whose verdict is not OK are
    drawn with a cross, runs without the figure (errors) are left out and
    counted in the title.

    Args:
        rows: The study's rows (:func:`~ocra_drake.sweep.study.collect_rows`).
        parameters: The parameter paths, in the sweep's order.
        figure: The figure's column (e.g. ``tasks.ComTask.rms_error``).
        path: The PNG to write.
        x: The parameter on the x axis ("" for the first one).
        title: Above the plot.
    """
    from matplotlib.figure import Figure

    parameters = list(parameters)
    x = x or parameters[0]
    others = [p for p in parameters if p != x]
    xs_all = [row.get(x) for row in rows]
    numeric_x = all(_is_number(v) for v in xs_all)
    categories = list(dict.fromkeys(repr(v) for v in xs_all))
    series: dict[str, list] = {}
    missing = 0
    for row in rows:
        value = row.get(figure)
        if not _is_number(value) or not math.isfinite(float(value)):
            missing += 1
            continue
        label = ", ".join(f"{p}={row.get(p)!r}" for p in others)
        xv = row[x] if numeric_x else categories.index(repr(row[x]))
        series.setdefault(label, []).append((xv, float(value), row.get("status") == "ok"))
    fig = Figure(figsize=(7, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for label, points in series.items():
        points.sort(key=lambda p: p[0])
        xs = [p[0] for p in points]
        is_grid = len(set(xs)) == len(xs)
        ax.plot(xs, [p[1] for p in points], "-" if is_grid else "", marker="o", label=label or None)
        bad = [p for p in points if not p[2]]
        if bad:
            ax.plot(
                [p[0] for p in bad],
                [p[1] for p in bad],
                "x",
                color="red",
                markersize=9,
                label="verdict not OK" if label == next(iter(series)) else None,
            )
    if not numeric_x:
        ax.set_xticks(range(len(categories)), categories)
    elif min(xs_all) > 0 and max(xs_all) >= 10 * min(xs_all):
        # Values over a decade or more (gains, weights): a log axis, ticks at the values.
        ax.set_xscale("log")
        ticks = sorted(set(xs_all))
        if len(ticks) <= 12:
            ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
            ax.minorticks_off()
    ax.set_xlabel(x)
    ax.set_ylabel(figure)
    ax.grid(True, alpha=0.3)
    if any(label for label in series) or any(not p[2] for ps in series.values() for p in ps):
        ax.legend(fontsize="small")
    note = f" ({missing} run{'s' if missing != 1 else ''} without a value)" if missing else ""
    ax.set_title(f"{title}{note}", fontsize="medium")
    fig.savefig(path, dpi=90)


__all__ = ["plot_study"]
