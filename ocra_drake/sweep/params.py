"""The parameters a sweep varies, addressed by name.

Two kinds of paths: scenario fields (``solver``, ``plant_config.time_step``,
``pushes[0].force[1]``...) and task-set entries (``task.NAME.PARAM``, NAME with
shell wildcards), checked against what the scenario and the entry's type accept.
Task-set values are written into a copy of each run's task-set files
(:func:`apply_taskset`), read by the ordinary reader. Every error names the bad
path and the valid choices. See docs/studies.md ("Parameters by path").
"""

from __future__ import annotations

import dataclasses
import fnmatch
import re
from dataclasses import dataclass

from ocra_drake.exceptions import InvalidInputError

#: The prefix of task-set paths.
TASK_PREFIX = "task."

_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
_PATH = re.compile(rf"{_NAME}(\[\d+\])*(\.{_NAME}(\[\d+\])*)*")
_TOKEN = re.compile(rf"({_NAME})|\[(\d+)\]")


@dataclass(frozen=True)
class Parameter:
    """One parameter path, parsed.

    Attributes:
        path: As written.
        tokens: For a scenario field, its names (str) and list indices (int);
            empty for a task-set entry.
        task: For a task-set entry, the task's name (a pattern); else "".
        param: For a task-set entry, the ``<params>`` attribute; else "".
    """

    path: str
    tokens: tuple = ()
    task: str = ""
    param: str = ""

    @property
    def is_taskset(self) -> bool:
        return bool(self.task)


def parse_parameter(path) -> Parameter:
    """Parses a parameter path (its syntax only; :func:`check_scenario_path` checks the names).

    Raises:
        InvalidInputError: for a path that is not ``field[.field|[index]]...`` or
            ``task.NAME.PARAM``.
    """
    if not isinstance(path, str) or not path:
        raise InvalidInputError(f"parameter {path!r}: expected a name such as 'solver'")
    if path.startswith(TASK_PREFIX):
        name, _, param = path[len(TASK_PREFIX) :].rpartition(".")
        if not name or not param:
            raise InvalidInputError(
                f"parameter {path!r}: a task-set parameter is task.NAME.PARAM, e.g. "
                "'task.ComTask.kp' or 'task.*Sole*.mu'"
            )
        return Parameter(path, task=name, param=param)
    if not _PATH.fullmatch(path):
        raise InvalidInputError(
            f"parameter {path!r}: expected field names and list indices such as 'solver', "
            "'plant_config.time_step' or 'pushes[0].force', or task.NAME.PARAM"
        )
    tokens = [name or int(index) for name, index in _TOKEN.findall(path)]
    return Parameter(path, tokens=tuple(tokens))


def _field_names(obj) -> list[str] | None:
    """The fields of a dataclass or of a Drake configuration struct, or None."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return [f.name for f in dataclasses.fields(obj)]
    fields = getattr(type(obj), "__fields__", None)
    if fields is not None:
        return [f.name for f in fields]
    return None


def check_scenario_path(param: Parameter, scenario) -> None:
    """Checks that a scenario path names fields and items the scenario has.

    Args:
        param: A scenario-field parameter.
        scenario: The base :class:`~ocra_drake.sim.SimScenario`.

    Raises:
        InvalidInputError: naming the path, the bad part and the valid choices.
    """
    obj = scenario
    where = ""
    last = len(param.tokens) - 1
    for i, token in enumerate(param.tokens):
        if isinstance(token, str):
            names = _field_names(obj)
            if names is None:
                raise InvalidInputError(
                    f"parameter {param.path!r}: {where or 'the scenario'} is a "
                    f"{type(obj).__name__}, it has no field {token!r}"
                )
            if token not in names:
                raise InvalidInputError(
                    f"parameter {param.path!r}: {where or 'the scenario'} has no field "
                    f"{token!r}; valid fields: {', '.join(names)}"
                )
            obj = getattr(obj, token)
            where = f"{where}.{token}" if where else token
        else:
            if not isinstance(obj, list):
                raise InvalidInputError(
                    f"parameter {param.path!r}: {where} is not a list (it is {obj!r})"
                )
            if token >= len(obj):
                raise InvalidInputError(
                    f"parameter {param.path!r}: {where} has {len(obj)} item(s) in the "
                    f"scenario, no [{token}] (valid indices: 0 to {len(obj) - 1}); give the "
                    f"item in the scenario and sweep its fields"
                    if obj
                    else f"parameter {param.path!r}: {where} is empty in the scenario; give "
                    f"{where}[{token}] there and sweep its fields"
                )
            obj = obj[token]
            where = f"{where}[{token}]"
        if obj is None and i < last:
            raise InvalidInputError(
                f"parameter {param.path!r}: {where} is not set in the scenario; give it "
                "there to sweep its fields"
            )


def apply_scenario(raw: dict, param: Parameter, value) -> None:
    """Sets a scenario path in a scenario's mapping (as a scenario file holds it).

    ``raw`` holds every field (Drake's ``yaml_dump_typed`` of the base
    scenario), and the path has been checked (:func:`check_scenario_path`).
    """
    obj = raw
    for token in param.tokens[:-1]:
        obj = obj[token]
    obj[param.tokens[-1]] = value


def _taskset_root(text: str, file: str):
    """The root element of a task-set document (OCRA's root-less files get one)."""
    from lxml import etree

    data = text.encode("utf-8")
    try:
        return etree.fromstring(data)
    except etree.XMLSyntaxError:
        body = text
        if body.lstrip().startswith("<?xml"):
            body = body[body.index("?>") + 2 :]
        try:
            return etree.fromstring(f"<taskSet>{body}</taskSet>".encode())
        except etree.XMLSyntaxError as e:
            raise InvalidInputError(f"{file}: not a task-set XML file: {e}") from None


def _entries(root):
    """(name, element) of each ``<task>`` and ``<constraint>`` of a document."""
    for element in root.iter("task", "constraint"):
        name = element.get("name") or (element.get("type") if element.tag == "constraint" else "")
        if name:
            yield name, element


def _xml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (int, str)):
        return str(value)
    if isinstance(value, (list, tuple)) and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
    ):
        return " ".join(_xml_value(v) for v in value)
    raise InvalidInputError(
        f"{value!r}: a task-set parameter takes a number, a word, true/false or a list of numbers"
    )


def apply_taskset(texts: dict[str, str], assignments: list[tuple[Parameter, object]]) -> dict:
    """Writes task-set parameters into copies of task-set files.

    Args:
        texts: File name → XML text of the run's task-set files.
        assignments: (task-set parameter, value) pairs, applied in order.

    Returns:
        File name → XML text with the values written in (files no parameter
        touches are returned as they were).

    Raises:
        InvalidInputError: naming the path when no entry matches NAME (with
            the entries' names), when an entry's type does not take PARAM
            (with the parameters it takes), or for a value of the wrong kind.
    """
    from lxml import etree

    from ocra_drake import registry

    if not assignments:
        return dict(texts)
    roots = {file: _taskset_root(text, file) for file, text in texts.items()}
    touched = set()
    for param, value in assignments:
        matched = 0
        for file, root in roots.items():
            for name, element in _entries(root):
                if not fnmatch.fnmatchcase(name, param.task):
                    continue
                matched += 1
                resolved = registry.resolve(element.get("type", ""))
                if resolved is None:
                    raise InvalidInputError(
                        f"parameter {param.path!r}: {file}: task {name!r} has an unknown type "
                        f"{element.get('type')!r}"
                    )
                info = resolved[0]
                accepted = list(info.xml.params)
                if param.param not in accepted:
                    raise InvalidInputError(
                        f"parameter {param.path!r}: task {name!r} ({info.name}) has no "
                        f"parameter {param.param!r}; its parameters: {', '.join(accepted)}"
                    )
                try:
                    text = _xml_value(value)
                except InvalidInputError as e:
                    raise InvalidInputError(f"parameter {param.path!r} = {e}") from None
                params = element.find("params")
                if params is None:
                    params = etree.SubElement(element, "params")
                params.set(param.param, text)
                touched.add(file)
        if not matched:
            names = [n for root in roots.values() for n, _ in _entries(root)]
            raise InvalidInputError(
                f"parameter {param.path!r}: no task called {param.task!r} in "
                f"{', '.join(roots)}; tasks: {', '.join(names)}"
            )
    return {
        file: (
            etree.tostring(roots[file], xml_declaration=True, encoding="utf-8").decode("utf-8")
            if file in touched
            else text
        )
        for file, text in texts.items()
    }


__all__ = [
    "TASK_PREFIX",
    "Parameter",
    "apply_scenario",
    "apply_taskset",
    "check_scenario_path",
    "parse_parameter",
]
