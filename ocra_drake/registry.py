"""The registry of task, contact and constraint types.

Each type lives in one module of :mod:`ocra_drake.tasks` or
:mod:`ocra_drake.constraints`, which declares, in one :class:`TypeInfo`
passed to :func:`register`:

- its type name as task sets write it, and OCRA's legacy aliases;
- its configuration dataclass (fields with units, defaults, checks), which
  also knows how to read itself from a parsed task-set entry;
- the Drake system class that builds it;
- what its XML element may contain (:class:`XmlRules`), a one-line summary
  and an example, for the task-set reader, the README and the tests.

The rest of the library learns the types from here: the task-set reader
(type names, aliases, per-type element rules), the server (which system to
build), the list of reserved names and the README's table of types. Adding
a type is one new module (plus its test file): the packages import every
module they contain.
"""

from __future__ import annotations

import enum
import importlib
import pkgutil
from collections.abc import Mapping
from dataclasses import dataclass, field

from ocra_drake.exceptions import InvalidInputError, OcraDrakeError


class Kind(enum.Enum):
    """What a type contributes to the controller."""

    #: An objective: a ``<task>`` in task sets.
    TASK = "task"
    #: A contact: force variables and their constraints; a ``<task>`` in task sets, as in OCRA.
    CONTACT = "contact"
    #: A constraint on the whole robot (limits, the equation of motion): a
    #: ``<constraint>`` in task sets.
    CONSTRAINT = "constraint"


class ParamKind(enum.Enum):
    """How a ``<params>`` attribute is read."""

    #: A finite number ≥ 0.
    NONNEGATIVE = "number >= 0"
    #: A finite number > 0.
    POSITIVE = "number > 0"
    #: Any finite number.
    REAL = "number"
    #: An integer ≥ 0.
    INTEGER = "integer >= 0"
    #: A subset of the letters X, Y, Z.
    AXES = "subset of XYZ"
    #: true or false.
    BOOL = "true or false"
    #: One word among the choices of :attr:`XmlParam.choices`.
    CHOICE = "one of the choices"


@dataclass(frozen=True)
class XmlParam:
    """One ``<params>`` attribute a type accepts.

    Attributes:
        kind: How it is read.
        field: The configuration field it sets (default: the attribute name).
        choices: Valid words for a CHOICE.
        unit: For the documentation.
    """

    kind: ParamKind
    field: str | None = None
    choices: tuple[str, ...] = ()
    unit: str = ""


class JointRule(enum.Enum):
    """How a type reads posture-style joints (``<joints>``, ``<jointIndexes>``, ``<weights>``)."""

    #: No joints.
    NONE = "none"
    #: Every robot joint; a ``<joints>`` list overrides the weight or desired
    #: value of the listed joints; ``<desired>`` has one value per robot joint.
    ALL_WITH_OVERRIDES = "all, listed joints override"
    #: The listed joints only (``<joints>`` or ``<jointIndexes>`` required);
    #: ``<desired>`` has one value per listed joint.
    SELECTED = "listed joints"
    #: The listed joints, or every robot joint when none is listed.
    SELECTED_OR_ALL = "listed joints, or all"


@dataclass(frozen=True)
class DesiredForm:
    """What a type's ``<desired>`` holds.

    Attributes:
        keys: Attribute names, in value order (e.g. ``("x", "y", "z")``); an
            attribute that is not given is NaN. None: text only, one number
            per selected joint.
        counts: Valid numbers of values as text (default: ``len(keys)``).
        quaternion: Whether the last four values are a (w, x, y, z)
            quaternion (normalized when read).
        relative: Whether ``relative="true"`` is accepted.
        description: How the message describes it, e.g. "3 (x y z)".
    """

    keys: tuple[str, ...] | None
    counts: tuple[int, ...] = ()
    quaternion: bool = False
    relative: bool = False
    description: str = ""

    @property
    def valid_counts(self) -> tuple[int, ...]:
        if self.counts:
            return self.counts
        return () if self.keys is None else (len(self.keys),)


POSITION = DesiredForm(("x", "y", "z"), relative=True, description="3 (x y z)")
QUATERNION = DesiredForm(("qw", "qx", "qy", "qz"), quaternion=True, description="4 (w x y z)")
POSE = DesiredForm(
    ("x", "y", "z", "qw", "qx", "qy", "qz"), quaternion=True, description="7 (x y z qw qx qy qz)"
)
JOINT_VALUES = DesiredForm(None, relative=True, description="one value per joint")
VECTOR3 = DesiredForm(("x", "y", "z"), description="3 (x y z)")


@dataclass(frozen=True)
class XmlRules:
    """What a type's XML element may contain.

    Attributes:
        params: ``<params>`` attributes it accepts (name → :class:`XmlParam`).
        segment: Whether it needs a ``<segment>`` (a robot frame) and takes an
            ``<offset>``.
        desired: What its ``<desired>`` holds, or None when it takes none.
        joints: How it reads joints.
        elements: Other single text elements it accepts (tag → meaning).
        required_elements: Tags among ``elements`` that must be given.
    """

    params: Mapping[str, XmlParam] = field(default_factory=dict)
    segment: bool = False
    desired: DesiredForm | None = None
    joints: JointRule = JointRule.NONE
    elements: Mapping[str, str] = field(default_factory=dict)
    required_elements: tuple[str, ...] = ()


#: The ``<params>`` every objective accepts.
TASK_PARAMS = {
    "weight": XmlParam(ParamKind.NONNEGATIVE, unit="-"),
    "hierarchyLevel": XmlParam(ParamKind.INTEGER, field="hierarchy_level"),
    "transitionTime": XmlParam(ParamKind.NONNEGATIVE, field="transition_time", unit="s"),
    # An ocra_drake extension: false starts the task off (a client activates it).
    "active": XmlParam(ParamKind.BOOL),
}
#: The gains of tasks with a PD law (seed eq. 1).
GAIN_PARAMS = {
    "kp": XmlParam(ParamKind.NONNEGATIVE, unit="1/s²"),
    "kd": XmlParam(ParamKind.NONNEGATIVE, unit="1/s"),
}
#: Axis selection of operational-space tasks.
AXES_PARAM = {"axes": XmlParam(ParamKind.AXES)}


@dataclass(frozen=True)
class AliasRule:
    """A legacy type name.

    Attributes:
        one_per_offset: The element holds several ``<offset>`` children, each
            one entry of the type named ``NAME_0``, ``NAME_1``, … (OCRA's
            ``ContactSetTaskManager``).
    """

    one_per_offset: bool = False


@dataclass(frozen=True)
class TypeInfo:
    """Everything the library knows about one type, declared by its module.

    Attributes:
        name: The type name as task sets write it (``type="..."``).
        kind: Task, contact or constraint.
        config: Its configuration dataclass (a subclass of
            :class:`~ocra_drake.config.EntryConfig` with a ``from_spec``
            classmethod).
        system: The LeafSystem class, built as
            ``system(model=..., config=..., build=...)``.
        summary: One line for the README's table.
        xml: What its XML element may contain.
        aliases: Legacy names (name → :class:`AliasRule`).
        example: An XML element using it (docs and tests), with ``{type}`` where
            its type name goes (so that the name is written once).
        default: For constraints: added to every controller unless disabled.
        required: For constraints: cannot be disabled.
    """

    name: str
    kind: Kind
    config: type
    system: type
    summary: str
    xml: XmlRules
    aliases: Mapping[str, AliasRule] = field(default_factory=dict)
    example: str = ""
    default: bool = False
    required: bool = False

    @property
    def example_xml(self) -> str:
        """:attr:`example` with the type name filled in."""
        return self.example.replace("{type}", self.name)


_TYPES: dict[str, TypeInfo] = {}
_LOADED = False
#: The packages whose modules register types, strategies and trajectory kinds (imported on
#: first use).
_PACKAGES = (
    "ocra_drake.tasks",
    "ocra_drake.constraints",
    "ocra_drake.controllers.strategies",
    "ocra_drake.trajectories",
)


def register(info: TypeInfo) -> TypeInfo:
    """Adds a type (called once by its module, at import).

    Raises:
        OcraDrakeError: when the name or an alias is already taken.
    """
    taken = {n.lower(): t.name for t in _TYPES.values() for n in (t.name, *t.aliases)}
    for name in (info.name, *info.aliases):
        if name.lower() in taken and taken[name.lower()] != info.name:
            raise OcraDrakeError(
                f"type name {name!r} of {info.name!r} is already used by {taken[name.lower()]!r}"
            )
    _TYPES[info.name] = info
    return info


def _load() -> None:
    global _LOADED
    if _LOADED:
        return
    _LOADED = True
    for package_name in _PACKAGES:
        package = importlib.import_module(package_name)
        for module in pkgutil.iter_modules(package.__path__):
            importlib.import_module(f"{package_name}.{module.name}")


def types() -> tuple[TypeInfo, ...]:
    """Every registered type, tasks first, then contacts, then constraints, by name."""
    _load()
    order = {Kind.TASK: 0, Kind.CONTACT: 1, Kind.CONSTRAINT: 2}
    return tuple(sorted(_TYPES.values(), key=lambda t: (order[t.kind], t.name)))


def type_names(kinds: tuple[Kind, ...] = tuple(Kind)) -> tuple[str, ...]:
    """The names of the registered types of the given kinds."""
    return tuple(t.name for t in types() if t.kind in kinds)


def get(name: str) -> TypeInfo:
    """The type called ``name`` (exact name).

    Raises:
        OcraDrakeError: naming the registered types.
    """
    _load()
    try:
        return _TYPES[name]
    except KeyError:
        raise OcraDrakeError(
            f"no registered type {name!r}{did_you_mean(name, type_names())}; types: "
            f"{', '.join(type_names())}"
        ) from None


def did_you_mean(word: str, choices) -> str:
    """`` (did you mean 'X'?)`` for the choice closest to a misspelled ``word``, or ""."""
    import difflib

    by_lower = {c.lower(): c for c in choices}
    close = difflib.get_close_matches(str(word).lower(), list(by_lower), n=1, cutoff=0.6)
    return f" (did you mean {by_lower[close[0]]!r}?)" if close else ""


def resolve(written: str) -> tuple[TypeInfo, str | None, AliasRule | None] | None:
    """``(type, legacy name as written or None, alias rule or None)`` for a
    ``type`` attribute, case-insensitively; None if unknown."""
    lower = written.lower()
    for info in types():
        if info.name.lower() == lower:
            return info, None, None
        for alias, rule in info.aliases.items():
            if alias.lower() == lower:
                return info, written, rule
    return None


def legacy_names() -> dict[str, str]:
    """OCRA's legacy type names → the current type each means."""
    return {alias: t.name for t in types() for alias in t.aliases}


def type_of_config(config) -> TypeInfo:
    """The registered type whose configuration class is ``type(config)``."""
    for info in types():
        if type(config) is info.config:
            return info
    raise OcraDrakeError(
        f"{type(config).__name__} is not the configuration of a registered type; "
        f"types: {', '.join(type_names())}"
    )


def type_of_system(system) -> TypeInfo | None:
    """The registered type whose system class is ``type(system)``, or None."""
    for info in types():
        if type(system) is info.system:
            return info
    return None


# ----- strategies -------------------------------------------------------------------------------
#: How a controller combines its tasks (a task set chooses with
#: ``<controller strategy="..."/>``): name → the strategy class, each registered by
#: its own module of :mod:`ocra_drake.controllers.strategies` with
#: :func:`register_strategy` (weighted "wocra", strict hierarchy "hocra",
#: generalized hierarchy "ghc" are built in).
_STRATEGIES: dict[str, type] = {}
#: The strategy used when neither the caller nor the task set names one.
DEFAULT_STRATEGY = "wocra"


def register_strategy(cls: type) -> type:
    """Class decorator: makes a strategy selectable by its ``name`` attribute.

    Raises:
        InvalidInputError: for a missing name or one already taken.
    """
    name = getattr(cls, "name", None)
    if not name or not isinstance(name, str):
        raise InvalidInputError(f"{cls.__name__}: a strategy needs a name, got {name!r}")
    if name in _STRATEGIES and _STRATEGIES[name] is not cls:
        raise InvalidInputError(
            f"strategy name {name!r} is taken by {_STRATEGIES[name].__qualname__}"
        )
    _STRATEGIES[name] = cls
    return cls


def strategy_names() -> tuple[str, ...]:
    """The registered strategies' names, the built-in ones first."""
    _load()
    return tuple(_STRATEGIES)


def strategy_class(name: str) -> type:
    """The strategy registered as ``name``.

    Raises:
        InvalidInputError: naming the valid choices.
    """
    _load()
    try:
        return _STRATEGIES[name]
    except (KeyError, TypeError):
        raise InvalidInputError(
            f"strategy={name!r}: valid choices are {strategy_names()}"
        ) from None


# ----- trajectory kinds -------------------------------------------------------------------------
@dataclass(frozen=True)
class TrajectoryOption:
    """A kind's own ``<trajectory>`` attribute.

    Attributes:
        keyword: The system's constructor keyword it sets.
        read: How it is read: "flag", "positive" or a tuple of the valid words.
        vector_only: The value that needs a vector task (a position or joints),
            or None.
        why: Why, after the refusal of ``vector_only`` (": ..." or "; ...").
    """

    keyword: str
    read: str | tuple[str, ...]
    vector_only: object = None
    why: str = ""


@dataclass(frozen=True)
class TrajectoryKind:
    """One kind of ``<trajectory type="...">``: its name, its timing rule and its system.

    Attributes:
        name: The ``type`` as task sets write it (read case-insensitively).
        system: The trajectory system class it builds, called as
            ``system(waypoints=..., options=TrajectoryOptions(...), **own options)``.
        durations: Whether it may be timed by durations (else by its limits only).
        max_acceleration: Whether it takes ``maxAcceleration`` (every kind takes
            ``maxVelocity``).
        limits_required: The limits it needs ("maxVelocity", "maxAcceleration").
        options: Its own ``<trajectory>`` attributes, XML name → option.
        note: Why its timing rule is so, for the messages.
    """

    name: str
    system: type
    durations: bool = True
    max_acceleration: bool = True
    limits_required: tuple[str, ...] = ()
    options: Mapping[str, TrajectoryOption] = field(default_factory=dict)
    note: str = ""

    def build(self, waypoints, options, **own):
        """The trajectory system through ``waypoints`` (its TrajectoryOptions and own options)."""
        return self.system(waypoints=waypoints, options=options, **own)


#: ``<trajectory type="...">`` name → its kind, each registered by its own module of
#: :mod:`ocra_drake.trajectories` with :func:`register_trajectory_kind`.
_TRAJECTORY_KINDS: dict[str, TrajectoryKind] = {}


def register_trajectory_kind(kind: TrajectoryKind) -> TrajectoryKind:
    """Makes a trajectory kind selectable by its name (called once by its module, at import).

    Raises:
        OcraDrakeError: when the name is taken by another kind (case does not matter).
    """
    for name, other in _TRAJECTORY_KINDS.items():
        if name.lower() == kind.name.lower() and other.system is not kind.system:
            raise OcraDrakeError(
                f"trajectory kind {kind.name!r} is taken by {other.system.__qualname__}"
            )
    _TRAJECTORY_KINDS[kind.name] = kind
    return kind


def trajectory_kinds() -> tuple[TrajectoryKind, ...]:
    """Every registered trajectory kind, the built-in ones first."""
    _load()
    return tuple(_TRAJECTORY_KINDS.values())


def trajectory_kind(written: str) -> TrajectoryKind | None:
    """The kind a ``type`` attribute names, case-insensitively; None if unknown."""
    lower = written.lower()
    return next((k for k in trajectory_kinds() if k.name.lower() == lower), None)


#: Names of the systems the server adds itself, besides the default
#: constraints: a task or contact may not use them.
CONTROLLER_SYSTEM_NAMES = (
    "robot_model",
    "QpController",
)


def reserved_names() -> tuple[str, ...]:
    """Names a task or contact may not take: the controller's own systems and
    the default constraints (system names and port suffixes must be unique)."""
    defaults = tuple(t.name for t in types() if t.kind is Kind.CONSTRAINT and t.default)
    return (*CONTROLLER_SYSTEM_NAMES, *defaults)


def markdown_table() -> str:
    """The README's table of types (generated; a test keeps the README in step)."""
    lines = [
        "| type | kind | legacy names | what it does |",
        "| --- | --- | --- | --- |",
    ]
    for t in types():
        kind = t.kind.value + (" (default)" if t.default else "")
        legacy = ", ".join(f"`{a}`" for a in t.aliases) or "-"
        lines.append(f"| `{t.name}` | {kind} | {legacy} | {t.summary} |")
    return "\n".join(lines)


#: The control period a system assumes when it is built outside a controller, s.
DEFAULT_PERIOD = 1e-3


@dataclass(frozen=True)
class BuildContext:
    """What the server knows while it builds a controller's systems.

    Attributes:
        period: The control period, s.
        torque_limit_scale: The fraction of the effort limits the controller
            may use, in (0, 1].
        friction_cone: "linear" or "exact" to override every contact's
            friction-cone kind, or None to keep each contact's own.
        contacts: The contact systems built so far (name → system); contacts
            are built before tasks and constraints.
        velocity_limit_scale: The fraction of the model's velocity limits the
            joint velocity limits keep to (their ``scale``), in (0, 1]: the
            joint position limits never ask for more.
        command_delay_periods: The loop's command delay, control periods (the
            commands in flight the joint limits' prediction reads).
    """

    period: float = DEFAULT_PERIOD
    torque_limit_scale: float = 1.0
    velocity_limit_scale: float = 1.0
    command_delay_periods: int = 0
    friction_cone: str | None = None
    contacts: Mapping[str, object] = field(default_factory=dict)


def _field_docs(config_type: type) -> dict[str, str]:
    """Field → its line(s) in the ``Attributes:`` section of the class docstrings (the
    class's and its bases'), the units included."""
    import inspect

    docs: dict[str, str] = {}
    for cls in reversed(config_type.__mro__):
        text = inspect.getdoc(cls) or ""
        in_attributes, current = False, None
        for line in text.splitlines():
            stripped = line.strip()
            if stripped == "Attributes:":
                in_attributes = True
                continue
            if not in_attributes:
                continue
            if line and not line.startswith(" "):
                break  # the next section
            head, sep, rest = stripped.partition(": ")
            if sep and line.startswith("    ") and not line.startswith("     ") and " " not in head:
                current = head
                docs[current] = rest
            elif current and stripped:
                docs[current] += " " + stripped
    return docs


def describe_type(name: str) -> str:
    """What ``python -m ocra_drake.registry TYPE`` prints: the type's summary, its
    configuration's fields with their defaults and documentation (units), the XML
    ``<params>`` attributes, and its XML example.

    Raises:
        InvalidInputError: for an unknown type (with the registered names).
    """
    import dataclasses

    info = get(name)
    lines = [f"{info.name} ({info.kind.value}): {info.summary}", ""]
    lines.append(f"Configuration {info.config.__module__}.{info.config.__qualname__}:")
    docs = _field_docs(info.config)
    for f in dataclasses.fields(info.config):
        if f.name in ("source", "lines"):
            continue
        if f.default is not dataclasses.MISSING:
            default = repr(f.default)
        elif f.default_factory is not dataclasses.MISSING:
            default = repr(f.default_factory())
        else:
            default = "required"
        lines.append(f"  {f.name} = {default}")
        if f.name in docs:
            lines.append(f"      {docs[f.name]}")
    if info.xml.params:
        lines += ["", "XML <params> attributes:"]
        for attribute, param in info.xml.params.items():
            unit = f", {param.unit}" if param.unit and param.unit != "-" else ""
            choices = f": {', '.join(param.choices)}" if param.choices else ""
            field_name = param.field or attribute
            lines.append(f"  {attribute} ({param.kind.value}{choices}{unit}) -> {field_name}")
    if info.example:
        lines += ["", "XML example:", info.example_xml.strip()]
    return "\n".join(lines)


def main(argv=None) -> int:
    """``python -m ocra_drake.registry [TYPE]``: prints the Markdown table of the registered
    types, or one type's fields, defaults, units and XML example."""
    import argparse
    import sys

    parser = argparse.ArgumentParser(
        prog="python -m ocra_drake.registry",
        description="Print the table of registered task, contact and constraint types "
        "(the README's table of types), or, given a TYPE, its fields with units and "
        "defaults and its XML example.",
    )
    parser.add_argument("type", nargs="?", metavar="TYPE", help="a registered type name")
    args = parser.parse_args(argv)
    # Run as a script this module is __main__, a second copy whose registry the
    # type modules do not fill: print the package's.
    from ocra_drake import registry

    if args.type is None:
        print(registry.markdown_table())
        return 0
    try:
        print(registry.describe_type(args.type))
    except OcraDrakeError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
