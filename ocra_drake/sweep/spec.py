"""The ``sweep:`` section of a scenario file: which runs a study makes.

::

    sweep:
      grid:                      # every combination (the first parameter varies slowest)
        task.ComTask.kp: [20, 40, 60, 80, 100]
        solver: [osqp, daqp]
      random:                    # or: draws, `samples` of them (with a grid: per grid point)
        mass_scale: {uniform: [0.8, 1.2]}
        task.*Sole*.mu: {loguniform: [0.3, 1.0]}
        actuator_delay_ticks: {integers: [0, 2]}   # both ends included
        controller: [wocra, hocra]                 # a list: one of them, equally likely
      samples: 8
      seed: 0                    # of the draws
      figures: [ok, max_torque_ratio, tasks.*.rms_error]   # the table's columns
      plot: {figure: tasks.ComTask.rms_error, x: task.ComTask.kp}

Parameter paths: :mod:`ocra_drake.sweep.params`; figures:
:mod:`ocra_drake.sweep.table`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

from ocra_drake.exceptions import InvalidInputError
from ocra_drake.sweep.params import parse_parameter
from ocra_drake.sweep.table import DEFAULT_FIGURES

#: The keys of a ``sweep:`` section.
SWEEP_KEYS = ("grid", "random", "samples", "seed", "figures", "plot")
#: The distributions of ``random:`` (a list means a choice among its items).
DISTRIBUTIONS = ("uniform", "loguniform", "integers")


@dataclass(frozen=True)
class Distribution:
    """How one random parameter is drawn.

    Attributes:
        kind: "choice" (one of ``values``), or one of :data:`DISTRIBUTIONS`
            between ``values[0]`` and ``values[1]`` (both ends included for
            "integers").
        values: The choices, or [low, high].
    """

    kind: str
    values: tuple

    def draw(self, rng):
        """One value (a plain Python number or item), from a numpy ``Generator``."""
        if self.kind == "choice":
            return self.values[int(rng.integers(len(self.values)))]
        low, high = self.values
        if self.kind == "uniform":
            return float(rng.uniform(low, high))
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(low), math.log(high))))
        return int(rng.integers(low, high, endpoint=True))


@dataclass(frozen=True)
class PlotSpec:
    """The study's plot: ``figure`` against the parameter ``x`` (one line per
    combination of the other parameters); x "" for the first parameter."""

    figure: str
    x: str = ""


@dataclass(frozen=True)
class SweepSpec:
    """A ``sweep:`` section, read (see the module's doc).

    Attributes:
        grid: Parameter path → its values (every combination is run).
        random: Parameter path → its :class:`Distribution`.
        samples: Draws of the random parameters (per grid point).
        seed: Seed of the draws.
        figures: The table's figures (report fields; ``*`` for every task).
        plot: The plot, or None.
    """

    grid: dict = field(default_factory=dict)
    random: dict = field(default_factory=dict)
    samples: int = 0
    seed: int = 0
    figures: tuple = DEFAULT_FIGURES
    plot: PlotSpec | None = None

    @property
    def parameters(self) -> tuple[str, ...]:
        """Every parameter path, grid first."""
        return (*self.grid, *self.random)

    def points(self) -> list[dict]:
        """The runs' parameter values, in order: path → value, one dict per run.

        The grid's first parameter varies slowest; with random parameters,
        ``samples`` draws per grid point, from ``numpy.random.default_rng(seed)``.
        """
        import numpy as np

        names = list(self.grid)
        grid_points = [
            dict(zip(names, values, strict=True))
            for values in itertools.product(*self.grid.values())
        ]
        if not self.random:
            return grid_points
        rng = np.random.default_rng(self.seed)
        out = []
        for point in grid_points:
            for _ in range(self.samples):
                draw = {path: dist.draw(rng) for path, dist in self.random.items()}
                out.append({**point, **draw})
        return out


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _distribution(path: str, spec) -> Distribution:
    where = f"sweep.random[{path!r}]"
    if isinstance(spec, list):
        if not spec:
            raise InvalidInputError(f"{where}: an empty list of choices")
        return Distribution("choice", tuple(spec))
    if not isinstance(spec, dict) or len(spec) != 1:
        raise InvalidInputError(
            f"{where} = {spec!r}: expected a list of choices or one of "
            f"{{{', '.join(d + ': [low, high]' for d in DISTRIBUTIONS)}}}"
        )
    ((kind, bounds),) = spec.items()
    if kind not in DISTRIBUTIONS:
        raise InvalidInputError(
            f"{where}: unknown distribution {kind!r}; valid choices: {', '.join(DISTRIBUTIONS)} "
            "(or a list of choices)"
        )
    if not (isinstance(bounds, list) and len(bounds) == 2 and all(map(_number, bounds))):
        raise InvalidInputError(f"{where}.{kind} = {bounds!r}: expected [low, high], two numbers")
    low, high = bounds
    if not low < high:
        raise InvalidInputError(f"{where}.{kind} = {bounds!r}: expected low < high")
    if kind == "loguniform" and not low > 0:
        raise InvalidInputError(f"{where}.{kind} = {bounds!r}: expected low > 0")
    if kind == "integers" and not all(float(b).is_integer() for b in bounds):
        raise InvalidInputError(f"{where}.{kind} = {bounds!r}: expected whole numbers")
    if kind == "integers":
        low, high = int(low), int(high)
    return Distribution(kind, (low, high))


def _count(name: str, value, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise InvalidInputError(f"sweep.{name} = {value!r}: expected a whole number >= {minimum}")
    return value


def parse_sweep(raw) -> SweepSpec:
    """Reads a ``sweep:`` section (the mapping ``yaml.safe_load`` gives).

    Raises:
        InvalidInputError: naming the bad key or value and the valid choices.
    """
    if not isinstance(raw, dict):
        raise InvalidInputError(f"sweep = {raw!r}: expected a mapping with keys {SWEEP_KEYS}")
    unknown = [k for k in raw if k not in SWEEP_KEYS]
    if unknown:
        raise InvalidInputError(
            f"sweep: unknown key {unknown[0]!r}; valid keys: {', '.join(SWEEP_KEYS)}"
        )
    grid = raw.get("grid") or {}
    random = raw.get("random") or {}
    for name, section in (("grid", grid), ("random", random)):
        if not isinstance(section, dict):
            raise InvalidInputError(
                f"sweep.{name} = {section!r}: expected a mapping of parameter paths"
            )
        for path in section:
            parse_parameter(path)
    if not grid and not random:
        raise InvalidInputError("sweep: give the parameters to vary in 'grid' or 'random'")
    both = set(grid) & set(random)
    if both:
        raise InvalidInputError(f"sweep: {sorted(both)[0]!r} is both in grid and in random")
    for path, values in grid.items():
        if not isinstance(values, list) or not values:
            raise InvalidInputError(
                f"sweep.grid[{path!r}] = {values!r}: expected a non-empty list of values"
            )
    distributions = {path: _distribution(path, spec) for path, spec in random.items()}
    samples = raw.get("samples", 0)
    if random:
        samples = _count("samples", samples, 1)
    elif samples:
        raise InvalidInputError("sweep.samples: only with random parameters ('random:')")
    seed = _count("seed", raw.get("seed", 0), 0)
    figures = raw.get("figures", list(DEFAULT_FIGURES))
    if not isinstance(figures, list) or not all(isinstance(f, str) for f in figures) or not figures:
        raise InvalidInputError(f"sweep.figures = {figures!r}: expected a list of figure names")
    plot = raw.get("plot")
    if plot is not None:
        if isinstance(plot, str):
            plot = {"figure": plot}
        if not isinstance(plot, dict) or set(plot) - {"figure", "x"} or "figure" not in plot:
            raise InvalidInputError(
                f"sweep.plot = {plot!r}: expected {{figure: NAME, x: PARAMETER}} (x optional)"
            )
        plot = PlotSpec(figure=str(plot["figure"]), x=str(plot.get("x", "")))
    spec = SweepSpec(
        grid={path: list(values) for path, values in grid.items()},
        random=distributions,
        samples=samples,
        seed=seed,
        figures=tuple(figures),
        plot=plot,
    )
    if plot is not None and plot.x and plot.x not in spec.parameters:
        raise InvalidInputError(
            f"sweep.plot.x = {plot.x!r}: not a parameter of the sweep; parameters: "
            f"{', '.join(spec.parameters)}"
        )
    return spec


__all__ = ["DISTRIBUTIONS", "SWEEP_KEYS", "Distribution", "PlotSpec", "SweepSpec", "parse_sweep"]
