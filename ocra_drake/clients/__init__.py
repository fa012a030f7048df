"""Clients that drive a running controller's tasks and contacts (besides the
trajectory systems of :mod:`ocra_drake.trajectories`): :class:`SteppingClient`."""

from ocra_drake.clients.stepping import (
    Foot,
    StepPhase,
    SteppingClient,
    SteppingConfig,
    add_stepping,
)

__all__ = ["Foot", "StepPhase", "SteppingClient", "SteppingConfig", "add_stepping"]
