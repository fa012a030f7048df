"""Capture-point (divergent component of motion) task: balance past the ankle.

The task regulates the capture point ξ = c + ċ/ω of the linear inverted pendulum
(ω = √(g/h)) with the centre of pressure inside the support polygon, and asks the
centroidal angular momentum for what the centre of pressure cannot do (the hip and
arm strategy; Hofmann, Popovic & Herr, ICRA 2009). Each tick, world axes (x, y):

    ξ̇_des = ξ̇_ref + Kξ (ξ_ref − ξ),   r_des = ξ − ξ̇_des / ω   (the CMP it needs)

r_des is split into the centre of pressure p (in the support polygon shrunk by
``cop_margin``) and an angular-momentum shift r − p bounded by ``max_cmp_offset``
(:func:`ocra_drake.balance.cmp_split`), and the rows are

    CoM:      J_xy ν̇ + J̇ν_xy          = ω² (c_xy − r)
    momentum: (A_xy ν̇ + Ȧν_xy) / (m h) = g (−(r − p)_y, (r − p)_x) / h

(optionally with a CoM height row). The reference is a CoM reference [c; ċ; c̈], so
a CoM trajectory or the stepping client drives it like a CoM task. The manual (the
split, the support polygon, the error output, measured figures): docs/balance.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ocra_drake import registry
from ocra_drake.balance import (
    GRAVITY,
    capture_point,
    cmp_split,
    convex_hull,
    lip_omega,
    shrink_polygon,
)
from ocra_drake.config import rows_of
from ocra_drake.exceptions import ModelError
from ocra_drake.model import Requirements
from ocra_drake.parameters import ParameterSpec, check_nonnegative, check_nonnegative_or_nan
from ocra_drake.registry import POSITION, TASK_PARAMS, Kind, ParamKind, XmlParam, XmlRules
from ocra_drake.tasks.base import TaskConfig, TaskSystem, TaskTerm
from ocra_drake.terms import DV, Objective

#: A contact whose commanded normal force is above this fraction of the robot's weight
#: counts in the support polygon.
LOADED_FORCE_FRACTION = 0.01


@dataclass(frozen=True, kw_only=True)
class CapturePointTaskConfig(TaskConfig):
    """A capture-point task (horizontal balance, optionally the CoM height).

    Attributes:
        kp: Kξ, the capture point's gain, 1/s (required; ξ's error decays as
            e^(−Kξ t)). With Kξ = Kp/ω the task is, away from the support's
            edges, a CoM PD with Kp = ω Kξ and Kd = ω + Kξ.
        height_kp: Kp,z of the CoM height row, 1/s²; None: no height row (a CoM
            task with axes="Z" holds the height).
        height_kd: Kd,z, 1/s; None: 2√Kp,z.
        momentum_kp: Kk, the angular momentum's damping toward 0, 1/s.
        momentum_weight: The momentum rows' weight relative to ``weight``
            (they are in the CoM rows' unit, m/s²).
        max_cmp_offset: The largest CMP shift the angular momentum may add past
            the centre of pressure, m (the hip strategy's bound: a shift δ asks
            for k̇ = m g δ).
        cop_margin: How far inside the support polygon's edges the centre of
            pressure is asked to stay, m.
        height: The pendulum height h of ω = √(g/h), m; None: the CoM's height
            above the loaded support points, each tick.
        desired: (3,) desired CoM position, m (NaN entries: the start value),
            None to hold the start; the capture point's target is its x, y.
        desired_relative: ``desired`` is an offset from the start value.
    """

    name: str = "Balance"
    kp: float | None = None
    height_kp: float | None = None
    height_kd: float | None = None
    momentum_kp: float = 5.0
    momentum_weight: float = 0.1
    max_cmp_offset: float = 0.1
    cop_margin: float = 0.01
    height: float | None = None
    desired: tuple[float, float, float] | None = None
    desired_relative: bool = False

    def validate(self) -> None:
        super().validate()
        self.normalize_rows("kp", unit="1/s", maximum=1e3)
        self.normalize_rows("height_kp", allow_none=True, unit="1/s²", maximum=1e5)
        self.normalize_rows("height_kd", allow_none=True, unit="1/s", maximum=1e3)
        self.normalize_rows("momentum_kp", unit="1/s", maximum=1e3)
        self.normalize_rows("momentum_weight", maximum=1e6)
        self.normalize_rows("max_cmp_offset", unit="m", maximum=1.0)
        self.normalize_rows("cop_margin", unit="m", maximum=0.1)
        self.normalize_rows("height", allow_none=True, strict=True, unit="m", maximum=10.0)
        for name in (
            "kp",
            "height_kp",
            "height_kd",
            "momentum_kp",
            "momentum_weight",
            "max_cmp_offset",
            "cop_margin",
            "height",
        ):
            if np.ndim(getattr(self, name)):
                raise self.fail(name, f"{name}={getattr(self, name)!r}: expected one number")
        if self.height_kd is not None and self.height_kp is None:
            raise self.fail("height_kd", "height_kd needs height_kp (the height row)")
        self.normalize_vector("desired", 3, nan_ok=True)
        rows = 5 if self.height_kp is not None else 4
        if np.ndim(self.weight) and np.size(self.weight) != rows:
            raise self.fail(
                "weight", f"weight={self.weight!r}: expected a scalar or one value per row ({rows})"
            )

    @classmethod
    def from_spec(cls, spec):
        fields = cls.spec_fields(spec)
        if spec.desired is not None:
            fields["desired"] = spec.desired.values
            fields["desired_relative"] = spec.desired.relative
        return cls(**fields)


@dataclass(frozen=True)
class BalancePlan:
    """One tick of the capture-point law (world axes, horizontal: (x, y), m).

    Attributes:
        omega: ω, 1/s. height: h, m.
        capture_point: ξ. capture_point_ref: ξ_ref. rate: ξ̇_des, m/s.
        cmp_desired: r_des. cop: p (the centre of pressure asked for).
        momentum_shift: d (the damping's CMP shift). offset: δ (the angular
            momentum's extra shift). cmp: r = p + d + δ.
        com_acceleration: (2,) ω² (c − r), m/s².
        momentum_rate: (2,) the k̇_x, k̇_y asked for, N·m.
        support: (k, 2) the support polygon (unshrunk; empty when unknown).
    """

    omega: float
    height: float
    capture_point: np.ndarray
    capture_point_ref: np.ndarray
    rate: np.ndarray
    cmp_desired: np.ndarray
    cop: np.ndarray
    momentum_shift: np.ndarray
    offset: np.ndarray
    cmp: np.ndarray
    com_acceleration: np.ndarray
    momentum_rate: np.ndarray
    support: np.ndarray


class CapturePointTerm(TaskTerm):
    """The capture-point law's rows (see the module docstring).

    Rows: c̈_x, c̈_y, [c̈_z], then k̇_x, k̇_y / (m h). The reference is a CoM
    reference [c_ref (3); ċ_ref (3); c̈_ref (3)] (all three axes).
    """

    reference_size = 9

    def __init__(self, config: CapturePointTaskConfig, model, build=None):
        super().__init__(config, model, build)
        self.height_row = config.height_kp is not None
        self.num_rows = 5 if self.height_row else 4
        self._com_rows = 3 if self.height_row else 2
        # Without contacts (a term alone, or a robot standing on none) there is no
        # support polygon: the law without the split (p = r_des − d, δ = 0).
        contacts = dict(build.contacts) if build is not None else {}
        self.contact_names = tuple(contacts)
        self._point_keys = []
        start = 0
        self._force_slices = []
        self._frames = []
        for name, contact in contacts.items():
            self._frames.append(contact.frame_name)
            points = np.asarray(contact.term.support_points(), dtype=float).reshape(-1, 3)
            if 3 * len(points) != contact.term.force_size:
                raise ModelError(
                    f"contact {name!r}: {len(points)} support points for "
                    f"{contact.term.force_size} force variables (expected 3 per point)"
                )
            self._point_keys.append(
                tuple(Requirements.point(contact.frame_name, p) for p in points)
            )
            self._force_slices.append(slice(start, start + contact.term.force_size))
            start += contact.term.force_size
        self.commanded_size = start
        keys = tuple(k for keys in self._point_keys for k in keys)
        self.requirements = Requirements(com=True, centroidal=True, points=keys)
        self.mass = float(model.total_mass) if model is not None else 1.0
        self._loaded_force = LOADED_FORCE_FRACTION * self.mass * GRAVITY

    def parameter_specs(self) -> list[ParameterSpec]:
        c = self.config
        specs = [
            ParameterSpec(
                "kp", np.array([c.kp]), "1/s", check_nonnegative, doc="capture-point gain"
            ),
            ParameterSpec(
                "momentum_kp",
                np.array([c.momentum_kp]),
                "1/s",
                check_nonnegative,
                doc="angular momentum damping",
            ),
            ParameterSpec(
                "momentum_weight",
                np.array([c.momentum_weight]),
                "-",
                check_nonnegative,
                doc="momentum rows' weight relative to the weight",
            ),
            ParameterSpec(
                "max_cmp_offset",
                np.array([c.max_cmp_offset]),
                "m",
                check_nonnegative,
                doc="largest CMP shift from the angular momentum",
            ),
            ParameterSpec(
                "cop_margin",
                np.array([c.cop_margin]),
                "m",
                check_nonnegative,
                doc="centre of pressure's margin inside the support",
            ),
        ]
        if self.height_row:
            kd = np.nan if c.height_kd is None else c.height_kd
            specs += [
                ParameterSpec(
                    "height_kp", np.array([c.height_kp]), "1/s²", check_nonnegative, doc="height"
                ),
                ParameterSpec(
                    "height_kd",
                    np.array([kd]),
                    "1/s",
                    check_nonnegative_or_nan,
                    doc="height damping (NaN: 2√kp)",
                ),
            ]
        return [*specs, *super().parameter_specs()]

    def default_weight(self) -> np.ndarray:
        return rows_of(self.config.weight, self.num_rows)

    # ----- the support -----------------------------------------------------------------------
    def support_points(self, state, commanded_forces=None) -> np.ndarray:
        """(n, 3) world positions of the support points of the loaded bodies, m: every
        contact on a frame whose contacts carry, together, more than
        :data:`LOADED_FORCE_FRACTION` of the weight (every contact when
        ``commanded_forces`` is None or not finite).

        By frame, not by contact: a sole rocked onto its heels still spans its whole
        rectangle (its toe corners unloaded), or the support would shrink to the heel
        line and keep the centre of pressure on that edge, where the sole tips."""
        use_all = commanded_forces is None or not np.all(np.isfinite(commanded_forces))
        loaded = None
        if not use_all:
            load: dict = {}
            for frame, sl in zip(self._frames, self._force_slices, strict=True):
                f = np.asarray(commanded_forces[sl]).reshape(-1, 3)
                load[frame] = load.get(frame, 0.0) + float(f[:, 2].sum())
            loaded = {frame for frame, total in load.items() if total > self._loaded_force}
        points = []
        for frame, keys in zip(self._frames, self._point_keys, strict=True):
            if loaded is None or frame in loaded:
                points += [state.point(key).p_WP for key in keys]
        return np.array(points, dtype=float).reshape(-1, 3)

    # ----- the law ---------------------------------------------------------------------------
    def initial_reference(self, state) -> np.ndarray:
        current = np.array(state.com.p_WCom, dtype=float)
        desired = self.config.desired
        if desired is not None:
            desired = np.asarray(desired, dtype=float)
            if self.config.desired_relative:
                current = current + np.nan_to_num(desired, nan=0.0)
            else:
                current = np.where(np.isnan(desired), current, desired)
        return np.concatenate([current, np.zeros(6)])

    def plan(self, state, reference, params, commanded_forces=None) -> BalancePlan:
        """This tick's capture point, CMP split and targets (:class:`BalancePlan`)."""
        com = state.com
        c, v = com.p_WCom, com.v_WCom
        points = self.support_points(state, commanded_forces)
        if self.config.height is not None:
            height = float(self.config.height)
        else:
            ground = float(points[:, 2].mean()) if len(points) else 0.0
            height = float(c[2]) - ground
        omega = lip_omega(height)
        height = GRAVITY / omega**2
        xi = capture_point(c, v, omega)
        xi_ref = reference[0:2] + reference[3:5] / omega
        xi_rate_ref = reference[3:5] + reference[6:8] / omega
        rate = xi_rate_ref + float(params["kp"][0]) * (xi_ref - xi)
        r_desired = xi - rate / omega
        weight = self.mass * GRAVITY
        k = state.centroidal.k
        damping = -float(params["momentum_kp"][0]) * k[:2]
        shift = np.array([damping[1], -damping[0]]) / weight
        support = convex_hull(points[:, :2]) if len(points) else np.zeros((0, 2))
        if len(support):
            region = shrink_polygon(support, float(params["cop_margin"][0]))
            cop, offset, r = cmp_split(r_desired, region, shift, float(params["max_cmp_offset"][0]))
        else:  # no support known (a term alone): the law without the split
            cop, offset, r = r_desired - shift, np.zeros(2), r_desired
        arm = r - cop
        return BalancePlan(
            omega=omega,
            height=height,
            capture_point=xi,
            capture_point_ref=xi_ref,
            rate=rate,
            cmp_desired=r_desired,
            cop=cop,
            momentum_shift=shift,
            offset=offset,
            cmp=r,
            com_acceleration=omega**2 * (c[:2] - r),
            momentum_rate=weight * np.array([-arm[1], arm[0]]),
            support=support,
        )

    def objective(self, state, reference, params, commanded_forces=None) -> Objective:
        plan = self.plan(state, reference, params, commanded_forces)
        com, centroidal = state.com, state.centroidal
        nv = com.J.shape[1]
        n = self._com_rows
        A = np.empty((self.num_rows, nv))
        b = np.empty(self.num_rows)
        A[:n] = com.J[:n]
        b[:2] = plan.com_acceleration - com.Jdot_v[:2]
        if self.height_row:
            kp = float(params["height_kp"][0])
            kd = float(params["height_kd"][0])
            if np.isnan(kd):
                kd = 2.0 * np.sqrt(kp)
            c, v = com.p_WCom, com.v_WCom
            b[2] = (
                reference[8]
                + kp * (reference[2] - c[2])
                + kd * (reference[5] - v[2])
                - com.Jdot_v[2]
            )
        scale = 1.0 / (self.mass * plan.height)
        A[n:] = centroidal.A[:2] * scale
        b[n:] = (plan.momentum_rate - centroidal.Adot_v[:2]) * scale
        active = float(params["active"][0])
        weight = np.array(params["weight"], dtype=float) * active
        weight[n:] *= float(params["momentum_weight"][0])
        return Objective(
            name=self.config.name,
            A={DV: A},
            b=b,
            weight=weight,
            level=self.level,
            active=active > 0.0,
        )

    def error(self, state, reference) -> np.ndarray:
        """One value per row, m: ξ_ref − ξ (2), then c_ref,z − c_z with the height row,
        then −k_xy / (m h ω) (2; the momentum rows' target is k = 0, and k / (m h ω) is
        the capture-point shift the angular momentum stands for). ω from ``height`` or
        the CoM's height above every contact's support points."""
        com = state.com
        points = self.support_points(state)
        if self.config.height is not None:
            height = float(self.config.height)
        else:
            height = float(com.p_WCom[2]) - (float(points[:, 2].mean()) if len(points) else 0.0)
        omega = lip_omega(height)
        height = GRAVITY / omega**2
        xi = capture_point(com.p_WCom, com.v_WCom, omega)
        xi_ref = reference[0:2] + reference[3:5] / omega
        e = xi_ref - xi
        if self.height_row:
            e = np.append(e, reference[2] - com.p_WCom[2])
        k = np.asarray(state.centroidal.k, dtype=float)[:2]
        return np.concatenate([e, -k / (self.mass * height * omega)])


class CapturePointTask(TaskSystem):
    """Regulates the capture point with the CoP inside the support and the angular
    momentum for the rest (the hip strategy); optionally the CoM height.

    .. pydrake_system::

        name: CapturePointTask
        input_ports:
        - robot_state
        - reference
        - weight (optional)
        - active (optional)
        - commanded_forces (optional)
        output_ports:
        - command
        - objective
        - error

    - ``reference``: a CoM reference [c_ref (3) m; ċ_ref (3) m/s; c̈_ref (3) m/s²];
      unconnected, the task holds its desired (or start) CoM position.
    - ``commanded_forces``: the controller's ``contact_forces`` output (wired by
      the server): which contacts carried load at the last tick, for the support
      polygon. Unconnected (or NaN, after a failed QP): every contact.
    - ``error``: ξ_ref − ξ (m), the height error with the height row, and the
      angular momentum as a capture-point shift, −k_xy / (m h ω) (m).

    See :class:`~ocra_drake.tasks.base.TaskSystem` for the other ports.
    """

    Config = CapturePointTaskConfig
    Term = CapturePointTerm
    #: Input port → the controller output the server connects to it.
    controller_inputs: ClassVar[dict[str, str]] = {"commanded_forces": "contact_forces"}

    def __init__(self, *, model, config=None, build=None, **fields):
        super().__init__(model=model, config=config, build=build, **fields)
        self.commanded_forces_input = self.DeclareVectorInputPort(
            "commanded_forces", self.term.commanded_size
        )

    def command_extras(self, context) -> dict:
        port = self.commanded_forces_input
        return {"commanded_forces": port.Eval(context) if port.HasValue(context) else None}

    def balance_plan(self, context) -> BalancePlan:
        """The law's figures at this Context (capture point, CMP split, targets)."""
        state = self.robot_state_input.Eval(context)
        command = self.command_output.Eval(context)
        return self.term.plan(state, command.reference, command.params, **command.extras)


INFO = registry.register(
    registry.TypeInfo(
        name="CapturePoint",
        kind=Kind.TASK,
        config=CapturePointTaskConfig,
        system=CapturePointTask,
        summary="capture point (DCM) with the CoP in the support, angular momentum for the "
        "rest (hip strategy); optional CoM height",
        xml=XmlRules(
            params={
                "kp": XmlParam(ParamKind.NONNEGATIVE, unit="1/s"),
                "heightKp": XmlParam(ParamKind.NONNEGATIVE, field="height_kp", unit="1/s²"),
                "heightKd": XmlParam(ParamKind.NONNEGATIVE, field="height_kd", unit="1/s"),
                "momentumKp": XmlParam(ParamKind.NONNEGATIVE, field="momentum_kp", unit="1/s"),
                "momentumWeight": XmlParam(ParamKind.NONNEGATIVE, field="momentum_weight"),
                "maxCmpOffset": XmlParam(ParamKind.NONNEGATIVE, field="max_cmp_offset", unit="m"),
                "copMargin": XmlParam(ParamKind.NONNEGATIVE, field="cop_margin", unit="m"),
                "height": XmlParam(ParamKind.POSITIVE, unit="m"),
                **TASK_PARAMS,
            },
            desired=POSITION,
        ),
        example='<task name="Balance" type="{type}"><params kp="8" heightKp="60" '
        'momentumKp="5" momentumWeight="0.1" maxCmpOffset="0.08" weight="1"/></task>',
    )
)
