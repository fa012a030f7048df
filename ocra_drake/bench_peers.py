"""ocra_drake on the peers' benchmark problem, beside TSID, placo and pinocchio + proxsuite.

Usage (a Python with ocra_drake, pinocchio and icub-models)::

    python -m ocra_drake.bench_peers --peers ../shared/peers [--solver daqp]
        [--formulation acc-force] [--kernel compiled] [--name ocra_drake]

ocra_drake as a peer of ``../shared/peers/``: ``step(q, v, t) -> (τ, ν̇, ok)``
through the controller Diagram on ``tasksets/peers_problem.xml``, converting
between pinocchio's and Drake's conventions. See docs/commands.md
("ocra_drake.bench_peers").
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

import numpy as np

from ocra_drake.controllers.blas import single_threaded_blas
from ocra_drake.controllers.kernel import DEFAULT_KERNEL, KERNELS
from ocra_drake.controllers.qp import Regularization
from ocra_drake.robots.icub import make_icub_control_plant
from ocra_drake.rotations import cross
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import TASKSETS_DIR, read_taskset, robot_names

PEERS_TASKSET = TASKSETS_DIR / "peers_problem.xml"

#: The peers' regularization: 1e-5 on ‖f‖² only (scenario.FORCE_REG_W); no
#: regularization of ν̇ or τ.
PEERS_REGULARIZATION = Regularization(
    dv=0.0, tau=0.0, force=1e-5, internal_forces_only=False, force_total=0.0
)


class PeersController:
    """ocra_drake's ``step(q, v, t)`` on the peers' problem.

    Args:
        joint_names: The harness model's actuated joint names, in its q/v order.
        q0: The harness's initial q (pinocchio conventions).
        com_ref, hand_ref: The harness's reference functions ``f(t, start)
            -> (p, v, a)`` (scenario.com_ref / hand_ref).
        solver, formulation, kernel: As for
            :class:`~ocra_drake.server.WholeBodyController`.
    """

    def __init__(
        self, joint_names, q0, com_ref, hand_ref, *, solver, formulation, kernel=DEFAULT_KERNEL
    ):
        plant = make_icub_control_plant()
        frames, joints = robot_names(plant)
        taskset = read_taskset(PEERS_TASKSET, frames=frames, joints=joints)
        self.wbc = wbc = WholeBodyController(
            plant=plant,
            taskset=taskset,
            solver=solver,
            formulation=formulation,
            kernel=kernel,
            regularization=PEERS_REGULARIZATION,
        )
        self.plant = plant
        self.nq, self.nv = plant.num_positions(), plant.num_velocities()
        joints = [plant.GetJointByName(n) for n in joint_names]
        self._q_index = np.array([j.position_start() for j in joints])
        self._v_index = np.array([j.velocity_start() for j in joints])
        actuated = wbc.model.actuated_joint_names
        self._tau_index = np.array([actuated.index(n) for n in joint_names])
        base = plant.GetBodyByName("root_link")
        self._qb = base.floating_positions_start()
        self._vb = base.floating_velocities_start_in_v()
        self.com_ref, self.hand_ref = com_ref, hand_ref
        self.context = wbc.CreateDefaultContext()
        self._state_port = wbc.GetInputPort("estimated_state")
        self._com_port = wbc.GetInputPort("reference_ComTask")
        self._hand_port = wbc.GetInputPort("reference_LeftHand")
        x0 = self.drake_state(q0, np.zeros(len(q0) - 1))
        probe = plant.CreateDefaultContext()
        plant.SetPositionsAndVelocities(probe, x0)
        self.c0 = plant.CalcCenterOfMassPositionInWorld(probe)
        self.h0 = plant.GetFrameByName("l_hand").CalcPoseInWorld(probe).translation()
        self._state_port.FixValue(self.context, x0)
        self._com_port.FixValue(self.context, np.concatenate(com_ref(0.0, self.c0)))
        self._hand_port.FixValue(self.context, np.concatenate(hand_ref(0.0, self.h0)))
        wbc.ExecuteInitializationEvents(self.context)
        controller = wbc.controller
        self._ctrl_context = wbc.GetSubsystemContext(controller, self.context)
        self._status_port = controller.GetOutputPort("status")
        self._tau_port = controller.torques_output
        self._dv_port = controller.GetOutputPort("accelerations")

    def drake_state(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Drake's x = [q; ν] of pinocchio's (q, v)."""
        x = np.empty(self.nq + self.nv)
        qb, vb = self._qb, self._vb
        qx, qy, qz, qw = q[3:7] / np.linalg.norm(q[3:7])
        x[qb : qb + 4] = (qw, qx, qy, qz)
        x[qb + 4 : qb + 7] = q[:3]
        R = np.array(
            [
                [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
                [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
                [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)],
            ]
        )
        x[self._q_index] = q[7:]
        nq = self.nq
        x[nq + vb : nq + vb + 3] = R @ v[3:6]
        x[nq + vb + 3 : nq + vb + 6] = R @ v[:3]
        x[nq + self._v_index] = v[6:]
        self._R_WB = R
        return x

    def step(self, q, v, t):
        """(q, ν, t) → (τ (harness joint order), ν̇ (pinocchio conventions), ok)."""
        context = self.context
        self._state_port.FixValue(context, self.drake_state(q, v))
        self._com_port.FixValue(context, np.concatenate(self.com_ref(t, self.c0)))
        self._hand_port.FixValue(context, np.concatenate(self.hand_ref(t, self.h0)))
        context.SetDiscreteState(self.wbc.EvalUniquePeriodicDiscreteUpdate(context))
        ok = self._status_port.Eval(self._ctrl_context).success
        tau = self._tau_port.Eval(self._ctrl_context)[self._tau_index]
        dv = self._dv_port.Eval(self._ctrl_context)
        vb = self._vb
        R = self._R_WB
        w_B, v_B = v[3:6], v[:3]
        vdot = np.empty(len(v))
        vdot[:3] = R.T @ dv[vb + 3 : vb + 6] - cross(w_B, v_B)
        vdot[3:6] = R.T @ dv[vb : vb + 3]
        vdot[6:] = dv[self._v_index]
        return tau, vdot, ok


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m ocra_drake.bench_peers",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--peers", required=True, help="the peers' directory (scenario.py)")
    parser.add_argument("--solver", default="daqp")
    parser.add_argument("--formulation", default="acc-force")
    parser.add_argument("--kernel", choices=KERNELS, default=DEFAULT_KERNEL)
    parser.add_argument("--name", default=None, help="peer name in the results")
    args = parser.parse_args(argv)
    single_threaded_blas()
    peers = Path(args.peers)
    if not (peers / "scenario.py").is_file():
        what = "is not a folder" if not peers.is_dir() else "has no scenario.py"
        print(
            f"error: --peers {args.peers!r} {what}: give the peers' folder, the one holding "
            "scenario.py (e.g. --peers ../shared/peers)",
            file=sys.stderr,
        )
        return 2
    sys.path.insert(0, str(peers.resolve()))
    try:
        scenario = importlib.import_module("scenario")
    except ImportError as e:
        print(
            f"error: cannot import the peers' scenario.py from {args.peers}: {e} (its own "
            "imports: TSID, placo, pinocchio, proxsuite)",
            file=sys.stderr,
        )
        return 2
    import pydrake

    start = time.perf_counter()
    model = scenario.build_model()
    q0, _ = scenario.initial_state(model)
    controller = PeersController(
        scenario.actuated_joint_names(model),
        q0,
        scenario.com_ref,
        scenario.hand_ref,
        solver=args.solver,
        formulation=args.formulation,
        kernel=args.kernel,
    )
    setup_s = time.perf_counter() - start
    # The problem's sizes, from one tick at the start state; the Context's state is then
    # put back, so that the timed run starts as if this tick had not happened.
    start_state = controller.context.Clone()
    controller.step(q0, np.zeros(len(q0) - 1), 0.0)
    qp = controller.wbc.controller.last_problem(controller._ctrl_context).qp
    controller.context.SetTimeStateAndParametersFrom(start_state)
    equal = qp.lower == qp.upper
    suffix = "" if args.kernel == DEFAULT_KERNEL else f"_{args.kernel}"
    name = args.name or f"ocra_drake_{args.formulation}_{args.solver}{suffix}"
    scenario.run(
        name,
        {"drake": pydrake.__version__ if hasattr(pydrake, "__version__") else "1.51.1"},
        model,
        controller.step,
        problem_size={
            "n_var": int(qp.H.shape[0]),
            "n_eq": int(equal.sum()),
            "n_in": int((~equal & (np.isfinite(qp.lower) | np.isfinite(qp.upper))).sum()),
        },
        setup_s=setup_s,
        save_dir=scenario.save_dir_from_env(),
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
