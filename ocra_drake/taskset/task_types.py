"""Type names as a task-set file may write them (``type="..."``), from the registry.

The names, OCRA's legacy ``*TaskManager`` aliases and what each element may
contain are declared by the types' modules (:mod:`ocra_drake.registry`);
this module only does the reader's lookups and messages.
"""

from __future__ import annotations

from ocra_drake import registry
from ocra_drake.registry import Kind

#: The kinds each XML element holds.
ELEMENT_KINDS = {"task": (Kind.TASK, Kind.CONTACT), "constraint": (Kind.CONSTRAINT,)}


def resolve_type(type_text: str):
    """``(TypeInfo, legacy name or None, AliasRule or None)`` of a ``type`` attribute,
    or None if unknown (case does not matter)."""
    return registry.resolve(type_text)


def valid_types(element: str = "task") -> str:
    """The message part listing the valid types of an element."""
    kinds = ELEMENT_KINDS[element]
    names = registry.type_names(kinds)
    legacy = [a for t in registry.types() if t.kind in kinds for a in t.aliases]
    text = f"valid types are {', '.join(names)}"
    if legacy:
        text += f" (legacy: {', '.join(legacy)})"
    return text + "; case does not matter"
