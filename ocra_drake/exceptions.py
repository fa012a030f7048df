"""One exception hierarchy for ocra_drake, each carrying its diagnostics.

Every error the library raises on purpose derives from :class:`OcraDrakeError`;
those about bad input are also ``ValueError`` so that callers catching the
standard exception keep working.
"""

from __future__ import annotations


class OcraDrakeError(Exception):
    """Base class of every error raised by ocra_drake."""


class TaskSetError(OcraDrakeError, ValueError):
    """A task-set entry (file or configuration) is malformed or names something the robot lacks.

    Attributes:
        file: Path of the task-set file (``"<string>"`` for parsed text), or
            None for a configuration built in Python.
        line: 1-based line of the offending element, or None.
        task: Name of the task concerned, or None.
        reason: What is wrong, including the valid choices.
    """

    def __init__(
        self, reason: str, *, file: str | None, line: int | None = None, task: str | None = None
    ):
        self.file = file
        self.line = line
        self.task = task
        self.reason = reason
        where = ""
        if file is not None:
            where = f"{file}:{line}:" if line is not None else f"{file}:"
        who = f" task {task!r}:" if task is not None else ""
        super().__init__(f"{where}{who} {reason}".strip())


class TaskSetErrors(TaskSetError):  # noqa: N818 (several TaskSetError)
    """Several errors of one task set, each with its file and line (the reader goes on
    past a refused entry, so that one run reports them all).

    Attributes:
        errors: The errors, in file order (:class:`TaskSetError` each).
        file, line, task: The first error's.
    """

    def __init__(self, errors):
        self.errors = tuple(errors)
        first = self.errors[0]
        self.file, self.line, self.task = first.file, first.line, first.task
        self.reason = "\n".join(str(e) for e in self.errors)
        Exception.__init__(self, self.reason)


class ConfigError(TaskSetError):
    """A task or constraint configuration has a bad field value.

    Raised by the configuration dataclasses of :mod:`ocra_drake.tasks` and
    :mod:`ocra_drake.constraints`; the message names the field, the bad value
    and the valid range, and the file and line when the configuration was
    read from a task set.

    Attributes:
        field: Name of the configuration field concerned, or None.
    """

    def __init__(
        self,
        reason: str,
        *,
        file: str | None = None,
        line: int | None = None,
        task: str | None = None,
        field: str | None = None,
    ):
        self.field = field
        super().__init__(reason, file=file, line=line, task=task)


class ModelError(OcraDrakeError, ValueError):
    """A robot model lacks a frame or joint, or is not usable for control."""


class InvalidInputError(OcraDrakeError, ValueError):
    """A NaN/inf or mis-sized value reached an input port or parameter."""
