"""The compiled kernel writes the same problem as the Python terms, for every registered type.

For each registered type, a controller on iCub holding the type's own XML example
(plus what it needs: a task, a contact) is ticked at moving states with the Python
assembly and with the compiled one; every array of the tick's problem (the
regularization, the constraint rows and bounds, the variable bounds, the tasks'
weighted rows) must agree to 1e-10 relative, in every formulation, and the
controller says which types ran where.
"""

from __future__ import annotations

import numpy as np
import pytest
from utils import (
    EXAMPLE_POSTURE,
    EXAMPLE_SOLES,
    example_taskset,
    last_problem,
    moving,
    started,
    tick,
)

from ocra_drake import registry
from ocra_drake.controllers.formulations import FORMULATIONS
from ocra_drake.controllers.kernel import kernel_available
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import parse_taskset_string

#: Types the kernel implements (the others run through their Python term).
COMPILED = {
    "CoM",
    "Cartesian",
    "Orientation",
    "Pose",
    "FullPosture",
    "PartialPosture",
    "PointContact",
    "PlanarContact",
    "EquationOfMotion",
    "JointPositionLimits",
    "JointVelocityLimits",
    "TorqueLimits",
}


def problem_arrays(wbc, context):
    p = last_problem(wbc, context)
    return {
        "H": p.qp.H,
        "g": p.qp.g,
        "A": p.qp.A,
        "lower": p.qp.lower,
        "upper": p.qp.upper,
        "var_lower": p.qp.var_lower,
        "var_upper": p.qp.var_upper,
        "task_A": p.tasks.A,
        "task_b": p.tasks.b,
        "task_active": p.tasks.active.astype(float),
    }


def assert_same(python, compiled, label):
    for name, a in python.items():
        b = compiled[name]
        assert a.shape == b.shape, (label, name)
        np.testing.assert_array_equal(np.isinf(a), np.isinf(b), err_msg=f"{label} {name}")
        finite = np.isfinite(a)
        np.testing.assert_array_equal(a[~finite], b[~finite], err_msg=f"{label} {name}")
        scale = 1.0 + (np.abs(a[finite]).max() if finite.any() else 0.0)
        np.testing.assert_allclose(
            b[finite], a[finite], rtol=0, atol=1e-10 * scale, err_msg=f"{label} {name}"
        )


pytestmark = pytest.mark.skipif(not kernel_available(), reason="the kernel is not built")


@pytest.mark.parametrize("formulation", FORMULATIONS)
@pytest.mark.parametrize("info", registry.types(), ids=lambda info: info.name)
def test_the_compiled_rows_are_the_python_rows(icub_plant, standing_q, info, formulation):
    taskset = example_taskset(info)
    controllers = {
        kernel: WholeBodyController(
            plant=icub_plant, taskset=taskset, kernel=kernel, formulation=formulation
        )
        for kernel in ("python", "compiled")
    }
    start = moving(icub_plant, standing_q, seed=2)
    contexts = {k: started(w, start) for k, w in controllers.items()}
    for seed in (3, 4):
        x = moving(icub_plant, standing_q, seed=seed, joint_noise=0.05, velocity_noise=0.5)
        arrays = {}
        for kernel, wbc in controllers.items():
            context = contexts[kernel]
            if seed == 4 and wbc.contacts:  # a contact half way through switching off
                wbc.GetInputPort(f"active_{next(iter(wbc.contacts))}").FixValue(context, [0.5])
            tick(wbc, context, x)
            arrays[kernel] = problem_arrays(wbc, context)
        assert_same(arrays["python"], arrays["compiled"], f"{info.name} {formulation} {seed}")
    where = (
        controllers["compiled"]
        .controller._ws(
            controllers["compiled"].GetSubsystemContext(
                controllers["compiled"].controller, contexts["compiled"]
            )
        )
        .compiled.where
    )
    system = next(
        s
        for group in ("tasks", "contacts", "constraints")
        for s in getattr(controllers["compiled"], group).values()
        if registry.type_of_config(s.config) is info
    )
    expected = "compiled" if info.name in COMPILED else "python"
    assert where[type(system.term).__name__] == expected


@pytest.mark.parametrize("method", ["viability", "ocra"])
@pytest.mark.parametrize("integration", ["both", "exact", "semi_implicit"])
def test_the_compiled_joint_limits_are_the_python_ones_near_and_past_the_limits(
    icub_plant, standing_q, method, integration
):
    """Joints near, at and past their limits, moving toward them fast (where every branch
    of the bounds acts: braking, the stopping deceleration, the clamps, crossed sides),
    with one command in flight: the same rows and bounds from both assemblies."""
    xml = (
        EXAMPLE_POSTURE
        + EXAMPLE_SOLES
        + f'<constraint type="JointPositionLimits"><params method="{method}" '
        f'integration="{integration}" margin="0.01"/></constraint>'
        '<constraint type="JointVelocityLimits"><params scale="0.7"/></constraint>'
    )
    taskset = parse_taskset_string(f"<taskSet>{xml}</taskSet>", file="k.xml")
    controllers = {
        kernel: WholeBodyController(
            plant=icub_plant, taskset=taskset, kernel=kernel, command_delay_periods=1
        )
        for kernel in ("python", "compiled")
    }
    model = controllers["python"].model
    rng = np.random.default_rng(7)
    q_index, v_index = model.actuated_position_indices, model.actuated_velocity_indices
    lower, upper = model.position_lower[q_index], model.position_upper[q_index]
    contexts = {k: started(w, moving(icub_plant, standing_q)) for k, w in controllers.items()}
    for _ in range(3):
        x = moving(icub_plant, standing_q)
        q, v = x[: icub_plant.num_positions()], x[icub_plant.num_positions() :]
        # Each joint at a random place from 0.05 rad inside to 0.02 past a limit, moving
        # toward it at up to 1.5 times its velocity limit.
        toward_upper = rng.random(q_index.size) < 0.5
        depth = rng.uniform(-0.02, 0.05, q_index.size)
        q[q_index] = np.where(toward_upper, upper - depth, lower + depth)
        speed = rng.uniform(0.0, 1.5, q_index.size) * model.velocity_upper[v_index]
        v[v_index] = np.where(toward_upper, speed, -speed)
        arrays = {}
        for kernel, wbc in controllers.items():
            tick(wbc, contexts[kernel], x)
            arrays[kernel] = problem_arrays(wbc, contexts[kernel])
        assert_same(arrays["python"], arrays["compiled"], f"{method} {integration}")
