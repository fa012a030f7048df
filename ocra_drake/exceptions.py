"""One exception hierarchy for ocra_drake, each carrying its diagnostics."""

from __future__ import annotations


class OcraDrakeError(Exception):
    """Base class of every error raised by ocra_drake."""


class TaskSetError(OcraDrakeError, ValueError):
    """A task-set file is malformed or names something the robot lacks.

    Attributes:
        file: Path of the task-set file (or ``"<string>"``).
        line: 1-based line of the offending element, or None.
        task: Name of the task concerned, or None.
        reason: What is wrong, including the valid choices.
    """

    def __init__(self, reason: str, *, file: str, line: int | None = None, task: str | None = None):
        self.file = file
        self.line = line
        self.task = task
        self.reason = reason
        where = f"{file}:{line}" if line is not None else file
        who = f" task {task!r}:" if task is not None else ""
        super().__init__(f"{where}:{who} {reason}")


class ModelError(OcraDrakeError, ValueError):
    """A robot model lacks a frame or joint, or is not usable for control."""


class InvalidInputError(OcraDrakeError, ValueError):
    """A NaN/inf or mis-sized value reached an input port or parameter."""
