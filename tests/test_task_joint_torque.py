"""JointTorque: ‖S τ − τ_ref‖² on the listed joints (or all), its error against the
commanded torques, its configuration errors, one QP and one simulation."""

from __future__ import annotations

import numpy as np
import pytest
from utils import TASKSETS

from ocra_drake.config import JointSetting
from ocra_drake.exceptions import ConfigError, TaskSetError
from ocra_drake.model import RobotModel
from ocra_drake.server import WholeBodyController
from ocra_drake.sim import SimScenario, run_simulation
from ocra_drake.tasks.joint_torque import JointTorqueTaskConfig, JointTorqueTerm
from ocra_drake.taskset import parse_taskset_string, read_taskset
from ocra_drake.terms import TAU


@pytest.fixture(scope="module")
def model(icub_plant):
    return RobotModel(icub_plant)


def defaults(term) -> dict:
    return {spec.name: spec.default for spec in term.parameter_specs()}


def test_rows_select_the_listed_joints_by_name_and_index(model, rng):
    names = model.actuated_joint_names
    elbow = names.index("l_elbow")
    config = JointTorqueTaskConfig(
        name="t",
        joints=("neck_pitch", elbow, JointSetting(name="r_wrist_yaw", desired=0.3, weight=5.0)),
        desired=(0.1, -0.2, 9.0),
        weight=2.0,
    )
    term = JointTorqueTerm(config, model)
    selected = [names.index("neck_pitch"), elbow, names.index("r_wrist_yaw")]
    reference = term.initial_reference(None)
    objective = term.objective(None, reference, defaults(term))
    assert set(objective.A) == {TAU}
    tau = rng.normal(size=model.na)
    np.testing.assert_array_equal(objective.A[TAU] @ tau, tau[selected])
    np.testing.assert_array_equal(objective.b, [0.1, -0.2, 0.3])  # the joint's own des wins
    np.testing.assert_array_equal(objective.weight, [2.0, 2.0, 5.0])
    np.testing.assert_allclose(term.error(None, reference, tau), reference - tau[selected])
    assert np.isnan(term.error(None, reference)).all()  # nothing commanded: no error


def test_without_joints_every_actuated_joint_is_a_row_at_zero_torque(model):
    term = JointTorqueTerm(JointTorqueTaskConfig(name="t", weight=0.5), model)
    objective = term.objective(None, term.initial_reference(None), defaults(term))
    np.testing.assert_array_equal(objective.A[TAU], np.eye(model.na))
    np.testing.assert_array_equal(objective.b, np.zeros(model.na))


def test_xml_joints_desired_and_weights():
    xml = (
        '<task name="t" type="JointTorque"><params weight="3"/>'
        '<joints><joint name="neck_pitch"/><joint name="l_elbow" weight="7"/></joints>'
        "<desired>0.5 -1.5</desired></task>"
    )
    config = parse_taskset_string(xml, file="t.xml").configs[0]
    assert isinstance(config, JointTorqueTaskConfig)
    assert config.desired == (0.5, -1.5) and config.weight == 3.0
    assert config.joints[1].weight == 7.0


@pytest.mark.parametrize(
    ("fields", "field", "fragment"),
    [
        ({"joints": ("neck_pitch",), "desired": (1.0, 2.0)}, "desired", "one value per listed"),
        ({"joints": ("neck_pitch",), "weights": (1.0, 2.0)}, "weights", "one value per listed"),
        ({"desired": (1.0, float("nan"))}, "desired", "finite"),
        ({"joints": ("neck_pitch", "neck_pitch")}, None, None),
    ],
)
def test_bad_configurations_name_the_field(model, fields, field, fragment):
    if field is None:  # a repeated joint is refused when the robot's joints are known
        with pytest.raises(ConfigError, match="listed twice") as info:
            JointTorqueTerm(JointTorqueTaskConfig(name="t", **fields), model)
        assert info.value.field == "joints"
        return
    with pytest.raises(ConfigError, match=fragment) as info:
        JointTorqueTaskConfig(name="t", **fields)
    assert info.value.field == field


def test_a_desired_of_the_wrong_size_for_every_joint_is_refused_with_the_joint_list(model):
    with pytest.raises(ConfigError, match=r"desired has 3 values.*0: r_hip_pitch") as info:
        JointTorqueTerm(JointTorqueTaskConfig(name="t", desired=(1.0, 2.0, 3.0)), model)
    assert info.value.field == "desired"
    text = '<task name="t" type="JointTorque">\n<jointIndexes>0 1</jointIndexes>\n'
    with pytest.raises(TaskSetError, match="one per selected joint") as error:
        parse_taskset_string(text + "<desired>1 2 3</desired>\n</task>", file="bad.xml")
    assert str(error.value).startswith("bad.xml:3: task 't':")
    unknown = '<task name="t" type="JointTorque"><joints><joint name="nek_pitch"/></joints></task>'
    with pytest.raises(TaskSetError, match=r"unknown joint 'nek_pitch'.*neck_pitch"):
        parse_taskset_string(unknown, file="bad.xml", joints=model.actuated_joint_names)


def test_a_qp_with_a_heavy_torque_task_gives_the_desired_torques(icub_plant, standing_q):
    """Tolerance: 1e-3 N·m on the selected torques, and the equation of motion to 1e-6 N
    (N·m) with DAQP, an exact active-set solver (OSQP's tolerances leave ~1e-4 here)."""
    desired = {"neck_pitch": 0.5, "l_elbow": 2.0, "r_knee": -3.0}
    task = JointTorqueTaskConfig(
        name="jt", joints=tuple(desired), desired=tuple(desired.values()), weight=100.0
    )
    wbc = WholeBodyController(
        plant=icub_plant,
        taskset=[*read_taskset(TASKSETS / "standing.xml").configs, task],
        solver="daqp",
    )
    context = wbc.CreateDefaultContext()
    wbc.GetInputPort("estimated_state").FixValue(
        context, np.concatenate([standing_q, np.zeros(icub_plant.num_velocities())])
    )
    wbc.ExecuteInitializationEvents(context)
    # Before the first tick the command is 0: the error is the desired torque.
    np.testing.assert_allclose(wbc.GetOutputPort("error_jt").Eval(context), task.desired)
    context.SetDiscreteState(wbc.EvalUniquePeriodicDiscreteUpdate(context))
    assert wbc.GetOutputPort("status").Eval(context).success
    names = wbc.model.actuated_joint_names
    tau = wbc.GetOutputPort("actuation").Eval(context)
    selected = [names.index(n) for n in desired]
    np.testing.assert_allclose(tau[selected], task.desired, atol=1e-3)
    np.testing.assert_allclose(
        wbc.GetOutputPort("error_jt").Eval(context), np.array(task.desired) - tau[selected]
    )
    residual = eom_residual(wbc, context)
    assert np.abs(residual).max() < 1e-6


def eom_residual(wbc, context) -> np.ndarray:
    """M ν̇ + n − B τ − Σ J_kᵀ f_k of the controller's last solution."""
    controller = wbc.controller
    state = controller.robot_state_input.Eval(wbc.GetSubsystemContext(controller, context))
    dv = wbc.GetOutputPort("accelerations").Eval(context)
    tau = wbc.GetOutputPort("actuation").Eval(context)
    forces = wbc.GetOutputPort("contact_forces").Eval(context)
    residual = state.mass_matrix @ dv + state.nonlinear_terms - wbc.model.B @ tau
    start = 0
    for name in controller.contact_names:
        contact = wbc.contacts[name]
        J = contact.jacobian_output.Eval(wbc.GetSubsystemContext(contact, context)).J
        residual -= J.T @ forces[start : start + J.shape[0]]
        start += J.shape[0]
    return residual


def test_standing_with_passive_wrists():
    """tasksets/standing_torque.xml: zero torque on the six wrist joints, 2.5 s."""
    r = run_simulation(
        SimScenario(taskset=[str(TASKSETS / "standing_torque.xml")], duration=2.5, settle_time=1.5),
        progress=False,
    )
    assert r.completed and not r.fell, r.fall_reason or r.error
    assert r.qp_failures == 0
    assert r.tasks["ComTask"]["max_error_after_settle"] < 5e-3
    # The commanded wrist torques are 0 within 1e-3 N·m after settling ...
    assert r.tasks["PassiveWrists"]["max_error_after_settle"] < 1e-3
    # ... and the wrists really are passive: the hands sag under gravity, away from the
    # posture (standing.xml alone keeps every joint within 0.03 rad of it).
    assert r.tasks["FullPosture"]["final_error"] > 0.1
