"""Contact-wrench task: the total force (and moment) of the contacts of one frame, with a PI law.

The task is ‖G f − w_des‖² with w = G f the wrench all contacts fixed in one
frame apply to the robot (world axes, [M; F] or F) and w_des = w_ref + Kp ε +
Ki ∫ε, ε measured through the optional ``measured`` input (feed-forward when it
is not connected). The measured wrench, the integral's anti-windup and the gains
that keep the delayed loop stable are described in docs/types.md
("ContactWrench").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from pydrake.systems.framework import EventStatus

from ocra_drake import registry
from ocra_drake.config import rows_of
from ocra_drake.constraints.point_contact import INFO as POINT_CONTACT
from ocra_drake.exceptions import ConfigError, InvalidInputError, ModelError
from ocra_drake.model import Requirements
from ocra_drake.parameters import ParameterSpec, check_nonnegative
from ocra_drake.registry import (
    AXES_PARAM,
    TASK_PARAMS,
    DesiredForm,
    Kind,
    ParamKind,
    XmlParam,
    XmlRules,
)
from ocra_drake.rotations import skew
from ocra_drake.tasks.base import TaskConfig, TaskSystem, TaskTerm, parse_axes

#: ``<desired>`` of a wrench task: 3 numbers (the force) or 6 ([moment; force]), or attributes.
WRENCH = DesiredForm(
    ("mx", "my", "mz", "fx", "fy", "fz"),
    counts=(3, 6),
    description="3 (fx fy fz, N) or 6 (mx my mz N·m, fx fy fz N)",
)
#: Default anti-windup bound of a force row, as a fraction of the robot's weight.
DEFAULT_INTEGRAL_FRACTION = 0.2
#: Default anti-windup bound of a moment row: that force times this arm, m.
DEFAULT_MOMENT_ARM = 0.1


@dataclass(frozen=True, kw_only=True)
class ContactWrenchTaskConfig(TaskConfig):
    """A contact-wrench task.

    Attributes:
        frame: The robot frame F whose contacts' total wrench is controlled
            (OCRA's ``segment``); the controller must have at least one
            contact fixed in it.
        moment: Also control the moment about F's origin (rows [M; F]).
        axes: World axes of the force rows, e.g. "Z"; None for all three.
        desired_force: (3,) desired total force on the robot, world axes, N;
            None: 0 N.
        desired_moment: (3,) desired moment about Fo, world axes, N·m (only
            with ``moment``); None: 0 N·m.
        kp: Proportional gain on ε, dimensionless, scalar or one per row, ≥ 0
            (< 1, see the module's note on gains).
        ki: Integral gain, 1/s, scalar or one per row, ≥ 0.
        integral_limit: Anti-windup bound L of |Ki ∫ε| per row (N for force
            rows, N·m for moment rows), scalar or one per row; None: 0.2 m g
            for force rows and 0.1 m × 0.2 m g for moment rows.
    """

    frame: str = ""
    moment: bool = False
    axes: str | None = None
    desired_force: tuple[float, float, float] | None = None
    desired_moment: tuple[float, float, float] | None = None
    kp: float | tuple[float, ...] = 0.0
    ki: float | tuple[float, ...] = 0.0
    integral_limit: float | tuple[float, ...] | None = None

    def validate(self) -> None:
        super().validate()
        if not isinstance(self.frame, str) or not self.frame:
            raise self.fail("frame", f"frame={self.frame!r}: name the robot frame")
        if not isinstance(self.moment, (bool, np.bool_)):
            raise self.fail("moment", f"moment={self.moment!r}: expected True or False")
        self._set("moment", bool(self.moment))
        parse_axes(self)
        self.normalize_vector("desired_force", 3)
        self.normalize_vector("desired_moment", 3)
        if self.desired_moment is not None and not self.moment:
            raise self.fail(
                "desired_moment",
                f"desired_moment={self.desired_moment!r}: the task controls the moment only "
                "with moment=True",
            )
        self.normalize_rows("kp", unit="-")
        self.normalize_rows("ki", unit="1/s")
        self.normalize_rows("integral_limit", allow_none=True, unit="N or N·m")
        m = self.num_rows
        for name in ("weight", "kp", "ki", "integral_limit"):
            value = getattr(self, name)
            if value is not None and np.ndim(value) and np.size(value) != m:
                raise self.fail(
                    name, f"{name}={value!r}: expected a scalar or one value per row ({m})"
                )

    @property
    def num_rows(self) -> int:
        """Rows of the task: 3 moment rows (with ``moment``) and the selected force rows."""
        return (3 if self.moment else 0) + len(self.axes or "XYZ")

    @classmethod
    def from_spec(cls, spec):
        fields = cls.spec_fields(spec)
        fields["frame"] = spec.segment
        if spec.offset is not None:
            raise ConfigError(
                "<offset> is not used by a wrench task: its moment is about the frame's origin; "
                "name the frame in <segment> and remove the offset",
                file=spec.source.file,
                line=spec.lines.get("p_FP", spec.source.line),
                task=spec.name,
                field="offset",
            )
        if spec.desired is not None:
            values = np.asarray(spec.desired.values, dtype=float)
            line = spec.lines.get("desired")
            fields["lines"] = {**fields["lines"], "desired_force": line, "desired_moment": line}
            # An attribute that is not given is 0.
            if values.size == 3:
                fields["desired_force"] = np.nan_to_num(values, nan=0.0)
            else:
                fields["desired_force"] = np.nan_to_num(values[3:], nan=0.0)
                if not np.all(np.isnan(values[:3])):
                    fields["desired_moment"] = np.nan_to_num(values[:3], nan=0.0)
        return cls(**fields)


class ContactWrenchTerm(TaskTerm):
    """‖G f − w_des‖² over the force blocks of the contacts fixed in one frame.

    The reference is [M_ref (3) N·m; F_ref (3) N] with ``moment``, else
    [F_ref (3) N], world axes, force on the robot (all rows, whatever
    ``axes`` selects).

    Raises:
        ConfigError: when no contact of the controller (``build.contacts``)
            is fixed in the frame.
    """

    def __init__(self, config: ContactWrenchTaskConfig, model, build=None):
        super().__init__(config, model, build)
        contacts = dict(build.contacts) if build is not None else {}
        mine = {name: c for name, c in contacts.items() if c.frame_name == config.frame}
        if not mine:
            listing = ", ".join(f"{n}: {c.frame_name}" for n, c in contacts.items()) or "none"
            raise config.fail(
                "frame",
                f"frame={config.frame!r}: no contact of the controller is fixed in this frame; "
                f"a wrench task needs at least one (contacts, name: frame: {listing})",
            )
        self.contact_names = tuple(mine)
        self.moment = config.moment
        self.value_size = self.reference_size = 6 if config.moment else 3
        force_rows = parse_axes(config)
        self.rows = np.concatenate([np.arange(3), 3 + force_rows]) if config.moment else force_rows
        self.num_rows = len(self.rows)
        # Where each contact's forces sit in the controller's ``contact_forces`` output: its
        # force blocks, in the order the server built the contacts (the build context's).
        start, offsets = 0, {}
        for name, contact in contacts.items():
            offsets[name] = slice(start, start + contact.term.force_size)
            start += contact.term.force_size
        self.commanded_size = start
        self._commanded_slices = tuple(offsets[name] for name in mine)
        self.blocks = tuple(c.term.force_block for c in mine.values())
        self.support_points = []
        self._point_keys = []
        for name, contact in mine.items():
            points = np.asarray(contact.term.support_points(), dtype=float).reshape(-1, 3)
            if 3 * len(points) != contact.term.force_size:
                raise ModelError(
                    f"contact {name!r}: {len(points)} support points for "
                    f"{contact.term.force_size} force variables (expected 3 per point)"
                )
            self.support_points.append(points)
            self._point_keys.append(tuple(Requirements.point(config.frame, p) for p in points))
        self._origin_key = Requirements.point(config.frame, np.zeros(3))
        if config.moment:
            keys = (self._origin_key, *(k for keys in self._point_keys for k in keys))
            self.requirements = Requirements(points=keys)
        # The force rows of G do not depend on the state.
        self._force_maps = []
        for points in self.support_points:
            G = np.zeros((self.value_size, 3 * len(points)))
            G[-3:] = np.tile(np.eye(3), len(points))
            self._force_maps.append(G)
        if not config.moment:
            for i, G in enumerate(self._force_maps):
                self._force_maps[i] = G[self.rows]
                self._force_maps[i].setflags(write=False)
        g = float(np.linalg.norm(model.plant.gravity_field().gravity_vector()))
        bound = DEFAULT_INTEGRAL_FRACTION * model.total_mass * g
        default_limit = np.full(self.value_size, bound)
        if config.moment:
            default_limit[:3] = DEFAULT_MOMENT_ARM * bound
        self.integral_limit = (
            default_limit[self.rows]
            if config.integral_limit is None
            else rows_of(config.integral_limit, self.num_rows)
        )

    # ----- run-time parameters ---------------------------------------------------------------
    def parameter_specs(self) -> list[ParameterSpec]:
        m, c = self.num_rows, self.config
        return [
            ParameterSpec("kp", rows_of(c.kp, m), "-", check_nonnegative, doc="proportional gain"),
            ParameterSpec("ki", rows_of(c.ki, m), "1/s", check_nonnegative, doc="integral gain"),
            *super().parameter_specs(),
        ]

    # ----- the wrench map --------------------------------------------------------------------
    def wrench_map(self, state) -> dict:
        """G per force block (selected rows): the wrench [M; F] (or F) of this frame's
        contacts is Σ_blocks G_b f_b."""
        if not self.moment:
            return dict(zip(self.blocks, self._force_maps, strict=True))
        p_WFo = state.point(self._origin_key).p_WP
        A = {}
        for block, keys, G in zip(self.blocks, self._point_keys, self._force_maps, strict=True):
            G = G.copy()
            for i, key in enumerate(keys):
                G[:3, 3 * i : 3 * i + 3] = skew(state.point(key).p_WP - p_WFo)
            A[block] = G[self.rows]
        return A

    def commanded_wrench(self, state, commanded_forces: np.ndarray) -> np.ndarray:
        """G f (selected rows) for the controller's ``contact_forces`` output (all contacts)."""
        A = self.wrench_map(state)
        w = np.zeros(self.num_rows)
        for block, sl in zip(self.blocks, self._commanded_slices, strict=True):
            w += A[block] @ commanded_forces[sl]
        return w

    # ----- the PI law ------------------------------------------------------------------------
    def initial_reference(self, state) -> np.ndarray:
        c = self.config
        force = np.zeros(3) if c.desired_force is None else np.asarray(c.desired_force)
        if not self.moment:
            return force.astype(float).copy()
        moment = np.zeros(3) if c.desired_moment is None else np.asarray(c.desired_moment)
        return np.concatenate([moment, force]).astype(float)

    def epsilon(self, reference: np.ndarray, measured: np.ndarray | None) -> np.ndarray:
        """ε = w_ref − w_measured (selected rows); 0 without a measurement."""
        if measured is None:
            return np.zeros(self.num_rows)
        return (reference - measured)[self.rows]

    def desired_wrench(self, reference, params, measured=None, integral=None) -> np.ndarray:
        """w_des = w_ref + Kp ε + Ki ∫ε (selected rows)."""
        w = reference[self.rows] + params["kp"] * self.epsilon(reference, measured)
        if integral is not None:
            w = w + params["ki"] * integral
        return w

    def integrate(self, integral, reference, measured, ki, dt: float) -> np.ndarray:
        """One tick of ∫ε: clip(∫ε + ε dt, ±L/Ki), 0 on rows where Ki = 0 (N·s or N·m·s)."""
        bound = np.where(ki > 0, self.integral_limit / np.where(ki > 0, ki, 1.0), 0.0)
        return np.clip(integral + self.epsilon(reference, measured) * dt, -bound, bound)

    def objective(self, state, reference, params, measured=None, integral=None):
        b = self.desired_wrench(reference, params, measured, integral)
        return self.make_objective(self.wrench_map(state), b, params)

    def error(self, state, reference, measured=None, commanded_forces=None) -> np.ndarray:
        """w_ref − w_measured, or else w_ref − G f_commanded, or else NaN (selected rows)."""
        if measured is not None:
            return self.epsilon(reference, measured)
        if commanded_forces is not None:
            return reference[self.rows] - self.commanded_wrench(state, commanded_forces)
        return np.full(self.num_rows, np.nan)


class ContactWrenchTask(TaskSystem):
    """The total wrench of the contacts fixed in one frame, with the PI law of seed eq. 2.

    .. pydrake_system::

        name: ContactWrenchTask
        input_ports:
        - robot_state
        - reference
        - weight (optional)
        - active (optional)
        - measured (optional)
        - commanded_forces (optional)
        output_ports:
        - command
        - objective
        - error

    - ``reference``: [M_ref (3) N·m; F_ref (3) N] with ``moment``, else
      [F_ref (3) N] (world axes, force on the robot); unconnected, the task
      holds its desired wrench (0 by default).
    - ``measured``: the measured wrench, same layout (exported by the server
      as ``measured_<task>``; in ``ocra_drake.sim`` a
      :class:`~ocra_drake.sensors.ContactWrenchSensor` of the simulated
      plant). Unconnected: ε = 0, pure feed-forward.
    - ``commanded_forces``: the controller's ``contact_forces`` output (wired
      by the server), for ``error`` when nothing is measured.
    - ``error``: ε = w_ref − w_measured, or w_ref − G f_commanded without a
      measurement (selected rows, N·m and N).

    The integral ∫ε is discrete state (see the module docstring), updated
    every control period. See :class:`~ocra_drake.tasks.base.TaskSystem`
    for the other ports.
    """

    Config = ContactWrenchTaskConfig
    Term = ContactWrenchTerm
    #: Input port → the controller output the server connects to it.
    controller_inputs: ClassVar[dict[str, str]] = {"commanded_forces": "contact_forces"}
    #: Input ports the server exports as ``<port>_<task>``.
    exported_inputs: ClassVar[tuple[str, ...]] = ("measured",)

    def __init__(self, *, model, config=None, build=None, **fields):
        super().__init__(model=model, config=config, build=build, **fields)
        term = self.term
        self.measured_input = self.DeclareVectorInputPort("measured", term.value_size)
        self.commanded_forces_input = self.DeclareVectorInputPort(
            "commanded_forces", term.commanded_size
        )
        self._integral_index = self.DeclareDiscreteState(term.num_rows)
        self.period = float((build or registry.BuildContext()).period)
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._update_integral)

    def measured(self, context) -> np.ndarray | None:
        """The ``measured`` input (checked), or None when it is not connected."""
        port = self.measured_input
        if not port.HasValue(context):
            return None
        value = port.Eval(context)
        if not np.all(np.isfinite(value)):
            raise InvalidInputError(
                f"task {self.get_name()!r}: input port 'measured' has NaN or inf: {value!r}"
            )
        return value

    def integral(self, context) -> np.ndarray:
        """∫ε dt (selected rows; N·s, N·m·s) in this context."""
        return context.get_discrete_state(self._integral_index).get_value().copy()

    def _update_integral(self, context, discrete_state) -> EventStatus:
        params = self._params(context)
        measured = self.measured(context)
        vector = discrete_state.get_mutable_vector(self._integral_index)
        if measured is None or params["active"][0] <= 0.0:
            vector.SetFromVector(np.zeros(self.term.num_rows))
            return EventStatus.Succeeded()
        vector.SetFromVector(
            self.term.integrate(
                self.integral(context),
                self.reference(context),
                measured,
                params["ki"],
                self.period,
            )
        )
        return EventStatus.Succeeded()

    def command_extras(self, context) -> dict:
        """The measured wrench (or None) and ∫ε, for the term's objective."""
        return {
            "measured": self.measured(context),
            "integral": context.get_discrete_state(self._integral_index).get_value(),
        }

    def _calc_error(self, context, output) -> None:
        measured = self.measured(context)
        commanded = None
        state = None
        if measured is None:
            port = self.commanded_forces_input
            if port.HasValue(context):
                commanded = port.Eval(context)
                state = self.robot_state_input.Eval(context)
        output.SetFromVector(self.term.error(state, self.reference(context), measured, commanded))


INFO = registry.register(
    registry.TypeInfo(
        name="ContactWrench",
        kind=Kind.TASK,
        config=ContactWrenchTaskConfig,
        system=ContactWrenchTask,
        summary="total force (and moment) of a frame's contacts, world axes, N (PI law)",
        xml=XmlRules(
            params={
                "kp": XmlParam(ParamKind.NONNEGATIVE, unit="-"),
                "ki": XmlParam(ParamKind.NONNEGATIVE, unit="1/s"),
                "moment": XmlParam(ParamKind.BOOL),
                "integralLimit": XmlParam(
                    ParamKind.NONNEGATIVE, field="integral_limit", unit="N or N·m"
                ),
                **TASK_PARAMS,
                **AXES_PARAM,
            },
            segment=True,
            desired=WRENCH,
        ),
        # The task needs a contact in its frame: the example brings one.
        example='<task name="LeftSoleLoad" type="{type}"><segment>l_sole</segment>'
        '<params kp="0.2" ki="5" weight="0.001" axes="Z"/><desired fz="190"/></task>'
        f'<task name="LeftHeel" type="{POINT_CONTACT.name}"><segment>l_sole</segment>'
        '<params mu="1"/><offset x="-0.02" y="0" z="0" qw="0" qx="0.707107" qy="0.707107" '
        'qz="0"/></task>',
    )
)
