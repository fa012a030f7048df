"""Controllers: the QP assembly, the solver backends and the controller systems."""

from ocra_drake.controllers.qp import QpAssembler, QpMatrices, Regularization, VariableLayout
from ocra_drake.controllers.solvers import SOLVERS, DrakeProgramBackend, QpBackend, QpSolution
from ocra_drake.controllers.weighted import (
    ControllerStatus,
    ControlMode,
    FallbackPolicy,
    WeightedController,
)

__all__ = [
    "SOLVERS",
    "ControlMode",
    "ControllerStatus",
    "DrakeProgramBackend",
    "FallbackPolicy",
    "QpAssembler",
    "QpBackend",
    "QpMatrices",
    "QpSolution",
    "Regularization",
    "VariableLayout",
    "WeightedController",
]
