"""A study's table: one row per run, its parameters and the figures of its report.

A figure is a field of the run's JSON report (:class:`~ocra_drake.sim.SimReport`,
the content of ``python -m ocra_drake.sim --json``), a dotted path for what
is nested: ``max_torque_ratio``, ``qp_failures_unplanned``, ``ok``,
``tasks.ComTask.rms_error`` (a task's ``rms_error``, ``max_error``,
``final_error``, ``min_error`` or ``max_error_after_settle``),
``controller_time_ms.median``; ``tasks.*.rms_error`` is one column per task.

The default figures (:data:`DEFAULT_FIGURES`) are those the simulation
determines. Figures measured on the wall clock (:data:`WALL_CLOCK_FIGURES`)
may be asked for, but the table then depends on the machine and its load;
they are always in each run's ``report.json``.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json

from ocra_drake.exceptions import InvalidInputError

#: The table's figures unless the sweep names others.
DEFAULT_FIGURES = (
    "ok",
    "completed",
    "fell",
    "qp_failures_unplanned",
    "fallback_ticks",
    "max_torque_ratio",
    "max_foot_slip_m",
    "com_offset_xy_max_m",
    "com_sag_m",
    "torque_change_rms_nm",
    "tasks.*.rms_error",
)
#: Figures that depend on the machine's speed and load.
WALL_CLOCK_FIGURES = (
    "controller_time_ms",
    "real_time_factor",
    "wall_time_s",
    "tick_p999_ms",
    "max_solve_ms",
)
#: The columns before the parameters and after them.
RUN_COLUMN, STATUS_COLUMNS = "run", ("status", "error")


def report_fields() -> tuple[str, ...]:
    """The top-level fields of a run's JSON report."""
    from ocra_drake.sim.report import SimReport

    return (*(f.name for f in dataclasses.fields(SimReport) if f.name != "series"), "ok")


def task_statistics() -> tuple[str, ...]:
    """The statistics of each task in a report (``tasks.NAME.STAT``)."""
    from ocra_drake.sim.report import TaskReport

    return tuple(f.name for f in dataclasses.fields(TaskReport))


def check_figure(figure: str, task_names=None) -> None:
    """Checks a figure's name against the report's fields.

    Args:
        figure: As in the sweep (``tasks.*.rms_error``, ``max_torque_ratio``).
        task_names: The runs' task names (``tasks.NAME``), or None not to check them.

    Raises:
        InvalidInputError: naming the figure and the valid choices.
    """
    top, _, rest = figure.partition(".")
    fields = report_fields()
    if top not in fields:
        raise InvalidInputError(
            f"figure {figure!r}: the report has no field {top!r}; fields: {', '.join(fields)}"
        )
    if top != "tasks":
        return
    name, _, stat = rest.rpartition(".")
    stats = task_statistics()
    if not name or stat not in stats:
        raise InvalidInputError(
            f"figure {figure!r}: a task's figure is tasks.NAME.STAT (NAME '*' for every task) "
            f"with STAT one of {', '.join(stats)}"
        )
    if name != "*" and task_names is not None and name not in task_names:
        raise InvalidInputError(
            f"figure {figure!r}: no task {name!r}; tasks: {', '.join(task_names)}"
        )


def figure_value(report: dict, figure: str):
    """The value of a figure in a run's JSON report (None when it has none)."""
    obj = report
    tokens = figure.split(".")
    while tokens:
        if not isinstance(obj, dict):
            return None
        # Keys may hold dots (task names): the longest key that matches first.
        for j in range(len(tokens), 0, -1):
            key = ".".join(tokens[:j])
            if key in obj:
                obj, tokens = obj[key], tokens[j:]
                break
        else:
            return None
    return obj


def expand_figures(figures, reports) -> list[str]:
    """The table's figure columns: ``tasks.*.STAT`` becomes one per task of the reports."""
    out = []
    for figure in figures:
        if figure.startswith("tasks.*."):
            stat = figure[len("tasks.*.") :]
            names = dict.fromkeys(n for r in reports for n in (r.get("tasks") or {}))
            out += [f"tasks.{name}.{stat}" for name in names]
        else:
            out.append(figure)
    return list(dict.fromkeys(out))


def cell(value) -> str:
    """A value as the CSV writes it (floats exactly, by ``repr``)."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, dict, tuple)):
        return json.dumps(value, sort_keys=True)
    return str(value)


def to_csv(columns: list[str], rows: list[dict]) -> str:
    """The CSV text of a table."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([cell(row.get(c)) for c in columns])
    return out.getvalue()


def format_table(columns: list[str], rows: list[dict], *, max_error: int = 60) -> str:
    """A plain-text table (numbers to 4 significant digits) for the terminal."""

    def text(column, value):
        if isinstance(value, float):
            return f"{value:.4g}"
        s = cell(value)
        return s if column != "error" or len(s) <= max_error else s[: max_error - 1] + "…"

    cells = [[text(c, row.get(c)) for c in columns] for row in rows]
    widths = [max([len(c)] + [len(r[i]) for r in cells]) for i, c in enumerate(columns)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)) for r in cells]
    return "\n".join(line.rstrip() for line in lines)


__all__ = [
    "DEFAULT_FIGURES",
    "RUN_COLUMN",
    "STATUS_COLUMNS",
    "WALL_CLOCK_FIGURES",
    "cell",
    "check_figure",
    "expand_figures",
    "figure_value",
    "format_table",
    "report_fields",
    "task_statistics",
    "to_csv",
]
