"""Task type names as a task-set file may write them (``type="..."``).

The canonical names are :data:`ocra_drake.taskset.spec.TASK_TYPES`; this
module adds OCRA's legacy ``*TaskManager`` names and the case-insensitive
lookup the reader (:mod:`ocra_drake.taskset.reader`) does.
"""

from __future__ import annotations

from ocra_drake.taskset.spec import TASK_TYPES

__all__ = ["LEGACY_TASK_TYPES"]

#: OCRA's task type names from before 2016-09, and the current type each means.
LEGACY_TASK_TYPES = {
    "SegCartesianTaskManager": "Cartesian",
    "SegOrientationTaskManager": "Orientation",
    "SegPoseTaskManager": "Pose",
    "CoMTaskManager": "CoM",
    "FullPostureTaskManager": "FullPosture",
    "PartialPostureTaskManager": "PartialPosture",
    "ContactTaskManager": "PointContact",
    "ContactSetTaskManager": "PointContact",
}

_CURRENT_BY_LOWER = {t.lower(): t for t in TASK_TYPES}
_LEGACY_BY_LOWER = {t.lower(): t for t in LEGACY_TASK_TYPES}

#: The legacy type whose one ``<task>`` holds several point contacts.
_CONTACT_SET = "ContactSetTaskManager"

_POSTURES = ("FullPosture", "PartialPosture")
#: Task types that act on one robot frame (``<segment>``, ``<offset>``).
_FRAME_TASKS = ("Cartesian", "Orientation", "Pose", "PointContact")


def _resolve_type(type_text: str) -> tuple[str, str | None] | None:
    """``(type, legacy_type)`` of a ``type`` attribute, or None if unknown.

    ``type`` is the canonical name; ``legacy_type`` is ``type_text`` as
    written when it is a legacy name, else None. Case does not matter.
    """
    lower = type_text.lower()
    if lower in _CURRENT_BY_LOWER:
        return _CURRENT_BY_LOWER[lower], None
    if lower in _LEGACY_BY_LOWER:
        return LEGACY_TASK_TYPES[_LEGACY_BY_LOWER[lower]], type_text
    return None


def _is_contact_set(legacy: str | None) -> bool:
    """Whether a legacy type name is OCRA's ``ContactSetTaskManager``."""
    return legacy is not None and legacy.lower() == _CONTACT_SET.lower()


def _valid_types() -> str:
    return (
        f"valid types are {', '.join(TASK_TYPES)} "
        f"(legacy: {', '.join(LEGACY_TASK_TYPES)}; case does not matter)"
    )
