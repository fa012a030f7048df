"""Robot models shipped with ocra_drake (iCub: :mod:`ocra_drake.robots.icub`)."""

from ocra_drake.robots.icub import (
    ICUB_MODEL_DIR,
    ICUB_SOLE_CONTACT_POINTS,
    ICUB_SOLE_FRAMES,
    ICUB_TASK_FRAMES,
    ICUB_URDF,
    IcubSimulation,
    add_icub,
    add_icub_simulation,
    icub_standing_positions,
    make_icub_control_plant,
)

__all__ = [
    "ICUB_MODEL_DIR",
    "ICUB_SOLE_CONTACT_POINTS",
    "ICUB_SOLE_FRAMES",
    "ICUB_TASK_FRAMES",
    "ICUB_URDF",
    "IcubSimulation",
    "add_icub",
    "add_icub_simulation",
    "icub_standing_positions",
    "make_icub_control_plant",
]
