"""A study: the runs of a sweep, where each one's results live, and running the missing ones.

Each run lives in ``runs/KEY/`` of the study folder, KEY a stable hash of all
the run is (scenario, task-set text, robot file content); a study started again
runs only the runs without a result, and each run is seeded from its key, so its
results depend on nothing else. The folder's layout and the rules:
docs/studies.md ("The study folder").
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from ocra_drake.exceptions import InvalidInputError, TaskSetError
from ocra_drake.executors import Executor, make_executor, run_with_progress
from ocra_drake.sweep.params import (
    apply_scenario,
    apply_taskset,
    check_scenario_path,
    parse_parameter,
)
from ocra_drake.sweep.spec import SweepSpec, parse_sweep
from ocra_drake.sweep.table import (
    RUN_COLUMN,
    STATUS_COLUMNS,
    check_figure,
    expand_figures,
    figure_value,
    format_table,
    to_csv,
)


@dataclass(frozen=True)
class Run:
    """One run of a study.

    Attributes:
        key: Its stable hash (16 hex digits): the name of its folder.
        params: Parameter path → value, as the sweep gives them.
        scenario: The run's scenario mapping (a scenario file's content;
            ``taskset`` names the files of ``files``).
        files: Task-set file name → XML text (the parameters written in).
    """

    key: str
    params: dict
    scenario: dict
    files: dict

    @property
    def seed(self) -> int:
        """The seed of the global random generators during the run."""
        return int(self.key[:8], 16)

    def scenario_yaml(self) -> str:
        header = "".join(f"# {path} = {value!r}\n" for path, value in self.params.items())
        return (
            f"# Run {self.key} of a sweep (python -m ocra_drake.sim scenario.yaml runs it).\n"
            + header
            + yaml.safe_dump(self.scenario, sort_keys=False)
        )


@dataclass(frozen=True)
class RunJob:
    """What a worker needs to make one run (plain text: it travels to any worker)."""

    key: str
    scenario_yaml: str
    files: dict
    seed: int


@dataclass(frozen=True)
class Study:
    """The runs a sweep file describes.

    Attributes:
        source: The sweep file (for messages).
        spec: Its ``sweep:`` section.
        runs: The runs, in the sweep's order (repeated points once).
        repeated: How many points repeated an earlier one (random choices).
        task_names: The objectives' names in the runs' task sets.
    """

    source: str
    spec: SweepSpec
    runs: tuple[Run, ...]
    repeated: int = 0
    task_names: tuple[str, ...] = ()


@dataclass
class StudyResult:
    """What :func:`run_study` did.

    Attributes:
        folder: The study folder.
        columns: The table's columns.
        rows: One dict per run (column → value).
        executed: Keys of the runs run by this call.
        reused: Keys of the runs whose results existed.
        raised: Keys of the runs that raised (their row has the error).
        lost: Keys of the runs whose worker died (run again to retry them).
        table: The CSV file; plot: the PNG, or None.
    """

    folder: Path
    columns: list
    rows: list
    executed: list = field(default_factory=list)
    reused: list = field(default_factory=list)
    raised: list = field(default_factory=list)
    lost: list = field(default_factory=list)
    table: Path | None = None
    plot: Path | None = None

    @property
    def errors(self) -> list[dict]:
        """The rows of runs that raised, stopped on an error or were lost."""
        return [row for row in self.rows if row["status"] == "error"]


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _run_key(scenario: dict, files: dict) -> str:
    identity = copy.deepcopy(scenario)
    if identity.get("robot"):
        identity["robot"] = "sha256:" + _sha256(Path(identity["robot"]).read_bytes())
    identity["taskset"] = [_sha256(files[name].encode("utf-8")) for name in scenario["taskset"]]
    text = json.dumps(identity, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return _sha256(text.encode("utf-8"))[:16]


def _file_names(paths: list[str]) -> list[str]:
    """Names for a run's copies of its task-set files (unique, readable)."""
    names = [Path(p).name for p in paths]
    if len(set(names)) == len(names):
        return names
    return [f"{i}_{n}" for i, n in enumerate(names)]


def _taskset_paths(value, base_dir: Path, path: str) -> list[str]:
    files = [value] if isinstance(value, str) else value
    if not isinstance(files, list) or not files or not all(isinstance(f, str) for f in files):
        raise InvalidInputError(
            f"parameter {path!r} = {value!r}: expected a task-set file or a list of them"
        )
    out = [str((base_dir / f).resolve()) for f in files]
    for f in out:
        if not Path(f).is_file():
            raise InvalidInputError(f"parameter {path!r} = {value!r}: task-set file not found: {f}")
    return out


def plan_study(
    base: dict,
    spec: SweepSpec,
    *,
    base_dir: str | Path = ".",
    source: str = "<sweep>",
    duration: float | None = None,
) -> Study:
    """The runs of a sweep, every one checked before any runs.

    Args:
        base: The scenario's mapping (a scenario file without its ``sweep:``).
        spec: The sweep.
        base_dir: The folder relative paths start from (the sweep file's).
        source: The sweep file's name, for messages.
        duration: Simulated time of every run, s, instead of the scenario's.

    Raises:
        InvalidInputError: naming the bad parameter path, value or figure
            and the valid choices.
        FileNotFoundError: for a missing task-set file.
    """
    from pydrake.common.yaml import yaml_dump_typed

    from ocra_drake.sim.scenario import scenario_from_dict
    from ocra_drake.taskset import parse_taskset_string

    base_dir = Path(base_dir)
    scenario = scenario_from_dict(base, base_dir=base_dir, source=source)
    if duration is not None:
        scenario.duration = duration
    scenario.validate()
    params = [parse_parameter(path) for path in spec.parameters]
    for param in params:
        if not param.is_taskset:
            check_scenario_path(param, scenario)
    full = yaml.safe_load(yaml_dump_typed(scenario))
    texts: dict[str, str] = {}
    runs, seen, repeated = [], set(), 0
    task_names: dict[str, None] = {}
    for point in spec.points():
        where = ", ".join(f"{k}={v!r}" for k, v in point.items())
        raw = copy.deepcopy(full)
        taskset_assignments = []
        for param in params:
            value = point[param.path]
            if param.is_taskset:
                taskset_assignments.append((param, value))
                continue
            if param.tokens == ("taskset",):
                value = _taskset_paths(value, base_dir, param.path)
            apply_scenario(raw, param, value)
        paths = list(raw["taskset"])
        for p in paths:
            if p not in texts:
                if not Path(p).is_file():
                    raise FileNotFoundError(f"task-set file not found: {p}")
                texts[p] = Path(p).read_text(encoding="utf-8")
        names = _file_names(paths)
        files = apply_taskset(
            {n: texts[p] for n, p in zip(names, paths, strict=True)}, taskset_assignments
        )
        raw["taskset"] = names
        try:
            run_scenario = scenario_from_dict(raw, base_dir=base_dir, source=source)
            run_scenario.validate()
            for name, text in files.items():
                for spec_entry in parse_taskset_string(text, file=name).objectives:
                    task_names.setdefault(spec_entry.name)
        except (TaskSetError, InvalidInputError) as e:
            raise InvalidInputError(f"run {where}: {e}") from None
        key = _run_key(raw, files)
        if key in seen:
            repeated += 1
            continue
        seen.add(key)
        runs.append(Run(key=key, params=dict(point), scenario=raw, files=files))
    for figure in (*spec.figures, *([spec.plot.figure] if spec.plot else [])):
        check_figure(figure, tuple(task_names))
    return Study(source, spec, tuple(runs), repeated, tuple(task_names))


def load_study(path: str | Path, *, duration: float | None = None) -> Study:
    """Reads a scenario file with a ``sweep:`` section into a :class:`Study`.

    Raises:
        FileNotFoundError: for a missing file.
        InvalidInputError: naming the file, and the bad key, path or value.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"sweep file not found: {path}")
    try:
        raw = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as e:
        raise InvalidInputError(f"{path}: {e}") from None
    if not isinstance(raw, dict) or "sweep" not in raw:
        raise InvalidInputError(
            f"{path}: no 'sweep:' section (the parameters to vary; see ocra_drake.sweep)"
        )
    try:
        spec = parse_sweep(raw.pop("sweep"))
        return plan_study(raw, spec, base_dir=path.parent, source=str(path), duration=duration)
    except InvalidInputError as e:
        raise InvalidInputError(f"{path}: {e}") from None


def execute_run(job: RunJob) -> dict:
    """Makes one run in a worker; returns its JSON report as a dict.

    The run's files are written to a temporary folder (a worker need not see
    the study folder; the report names them without it), Python's and
    numpy's global generators are seeded with ``job.seed``, and the
    simulation runs without a progress bar.
    """
    import random
    import tempfile

    import numpy as np

    from ocra_drake.sim import load_scenario, run_simulation

    with tempfile.TemporaryDirectory(prefix=f"ocra_drake_run_{job.key}_") as tmp:
        for name, text in job.files.items():
            Path(tmp, name).write_text(text, encoding="utf-8")
        scenario_file = Path(tmp, "scenario.yaml")
        scenario_file.write_text(job.scenario_yaml, encoding="utf-8")
        scenario = load_scenario(scenario_file)
        random.seed(job.seed)
        np.random.seed(job.seed)
        report = run_simulation(scenario, progress=False)
        # The report names the run's files as its folder does, not the temporary copies.
        text = report.to_json().replace(str(Path(tmp).resolve()) + os.sep, "")
    return json.loads(text)


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def _read_json(path: Path):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def _write_inputs(folder: Path, run: Run) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in {"scenario.yaml": run.scenario_yaml(), **run.files}.items():
        target = folder / name
        if not target.is_file() or target.read_text(encoding="utf-8") != text:
            _write_atomic(target, text)


def _spec_json(spec: SweepSpec) -> dict:
    return {
        "grid": spec.grid,
        "random": {k: {d.kind: list(d.values)} for k, d in spec.random.items()},
        "samples": spec.samples,
        "seed": spec.seed,
        "figures": list(spec.figures),
        "plot": None if spec.plot is None else {"figure": spec.plot.figure, "x": spec.plot.x},
    }


def run_study(
    study: Study,
    folder: str | Path,
    *,
    executor: Executor | None = None,
    progress: bool = True,
    retry_failed: bool = False,
) -> StudyResult:
    """Runs the runs of a study that have no result yet, then writes its table and plot.

    Args:
        study: From :func:`load_study` or :func:`plan_study`.
        folder: The study folder (made if needed; see the module's doc).
        executor: Where the runs execute; None for the local process pool
            (:func:`~ocra_drake.executors.make_executor`).
        progress: A progress bar of the study on stderr (runs done, failed,
            time left).
        retry_failed: Run again the runs that raised before (their
            ``error.json``); otherwise their error is their result.

    Returns:
        What ran and the table. A run that raises is a row with its error;
        it does not stop the others.
    """
    folder = Path(folder)
    runs_dir = folder / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    _write_atomic(
        folder / "study.json",
        json.dumps(
            {
                "source": study.source,
                "sweep": _spec_json(study.spec),
                "runs": [{"key": r.key, "params": r.params} for r in study.runs],
            },
            indent=2,
            allow_nan=False,
        )
        + "\n",
    )
    result = StudyResult(folder=folder, columns=[], rows=[])
    todo = []
    for run in study.runs:
        run_dir = runs_dir / run.key
        _write_inputs(run_dir, run)
        failed_before = not retry_failed and _read_json(run_dir / "error.json") is not None
        if _read_json(run_dir / "report.json") is not None or failed_before:
            result.reused.append(run.key)
        else:
            todo.append(run)
    lost: dict[str, str] = {}
    if todo:
        jobs = [RunJob(r.key, r.scenario_yaml(), dict(r.files), r.seed) for r in todo]
        own = executor is None
        executor = make_executor() if own else executor
        try:
            for i, outcome in run_with_progress(
                executor, execute_run, jobs, desc="sweep", progress=progress
            ):
                run = todo[i]
                run_dir = runs_dir / run.key
                result.executed.append(run.key)
                if outcome.ok:
                    (run_dir / "error.json").unlink(missing_ok=True)
                    _write_atomic(
                        run_dir / "report.json",
                        json.dumps(outcome.value, indent=2, allow_nan=False) + "\n",
                    )
                elif outcome.lost:
                    lost[run.key] = outcome.error
                else:
                    _write_atomic(
                        run_dir / "error.json",
                        json.dumps(
                            {"error": outcome.error, "traceback": outcome.traceback}, indent=2
                        )
                        + "\n",
                    )
        finally:
            if own:
                executor.close()
    result.lost = list(lost)
    result.columns, result.rows = collect_rows(study, folder, lost=lost)
    result.raised = [
        row[RUN_COLUMN]
        for row in result.rows
        if row["status"] == "error" and row[RUN_COLUMN] not in lost
    ]
    result.table = folder / "table.csv"
    _write_atomic(result.table, to_csv(result.columns, result.rows))
    if study.spec.plot is not None:
        from ocra_drake.sweep.plot import plot_study

        result.plot = folder / "plot.png"
        plot_study(
            result.rows,
            study.spec.parameters,
            study.spec.plot.figure,
            result.plot,
            x=study.spec.plot.x,
            title=Path(study.source).name,
        )
    return result


def collect_rows(study: Study, folder: str | Path, *, lost=None) -> tuple[list, list]:
    """The table of a study from the results in its folder: (columns, rows).

    A row holds ``run`` (the key), each parameter, ``status`` ("ok": the run's
    verdict is OK; "not ok": it ran and broke a rule or fell; "error": it
    raised, stopped on an error, was lost or has not run), ``error``, and
    the figures.
    """
    runs_dir = Path(folder) / "runs"
    lost = lost or {}
    reports = {}
    for run in study.runs:
        report = _read_json(runs_dir / run.key / "report.json")
        if report is not None:
            reports[run.key] = report
    figures = expand_figures(study.spec.figures, reports.values())
    columns = [RUN_COLUMN, *study.spec.parameters, *STATUS_COLUMNS, *figures]
    rows = []
    for run in study.runs:
        row = {RUN_COLUMN: run.key, **run.params}
        report = reports.get(run.key)
        if report is not None:
            error = report.get("error")
            row["status"] = "error" if error else "ok" if report.get("ok") else "not ok"
            row["error"] = error
            for figure in figures:
                row[figure] = figure_value(report, figure)
        else:
            failure = _read_json(runs_dir / run.key / "error.json")
            row["status"] = "error"
            row["error"] = (
                failure["error"]
                if failure
                else lost.get(run.key, "not run (start the study again to run it)")
            )
        rows.append(row)
    return columns, rows


def summary(study: Study, result: StudyResult) -> str:
    """What the command prints: the runs (parameters, status, the plotted figure or
    the tasks' errors), what ran, and where the files are."""
    figures = [c for c in result.columns[len(study.spec.parameters) + 3 :]]
    plotted = study.spec.plot.figure if study.spec.plot else None
    shown = [plotted] if plotted in figures else [c for c in figures if c.startswith("tasks.")][:2]
    lines = [
        format_table([RUN_COLUMN, *study.spec.parameters, *STATUS_COLUMNS, *shown], result.rows),
        f"{len(study.runs)} runs: {len(result.executed)} run now, {len(result.reused)} "
        f"reused from {result.folder}, {len(result.errors)} with an error"
        + (f" ({study.repeated} repeated points merged)" if study.repeated else ""),
        f"  table   {result.table}",
    ]
    if result.plot is not None:
        lines.append(f"  plot    {result.plot}")
    if result.lost:
        lines.append(
            f"  {len(result.lost)} runs lost with their worker: run the same command again to "
            "retry them"
        )
    return "\n".join(lines)


__all__ = [
    "Run",
    "RunJob",
    "Study",
    "StudyResult",
    "collect_rows",
    "execute_run",
    "load_study",
    "plan_study",
    "run_study",
    "summary",
]
