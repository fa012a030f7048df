"""Controllers: the controller system, its strategies, the QP assembly and the solver backends."""

from ocra_drake.controllers.controller import ControllerStatus, QpController
from ocra_drake.controllers.fallback import ControlMode, FallbackPolicy
from ocra_drake.controllers.problem import TaskRows, TickProblem
from ocra_drake.controllers.qp import QpAssembler, QpMatrices, Regularization, VariableLayout
from ocra_drake.controllers.solvers import SOLVERS, DrakeProgramBackend, QpBackend, QpSolution

__all__ = [
    "SOLVERS",
    "ControlMode",
    "ControllerStatus",
    "DrakeProgramBackend",
    "FallbackPolicy",
    "QpAssembler",
    "QpBackend",
    "QpController",
    "QpMatrices",
    "QpSolution",
    "Regularization",
    "TaskRows",
    "TickProblem",
    "VariableLayout",
]
