"""The type registry is the one source of the library's types: what is registered, what
the task-set reader accepts and what the server builds are the same set, each type name
is written once in the library, and the README's table comes from the registry."""

from __future__ import annotations

import ast
import inspect
import io
import re
import tokenize
from pathlib import Path

import pytest

from ocra_drake import registry
from ocra_drake.exceptions import TaskSetError
from ocra_drake.registry import Kind
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import parse_taskset_string

LIBRARY = Path(registry.__file__).resolve().parent
README = LIBRARY.parent / "README.md"
#: A task so that a controller can be built around a contact or a constraint.
POSTURE = '<task name="support_posture" type="FullPosture"><params kp="1" weight="1"/></task>'


def system_classes_on_disk() -> dict[str, str]:
    """The concrete task, contact and constraint systems the type packages define, found
    by reading their source files (not through the registry): class name → module
    file name. A system is a class derived, directly or through other classes of the
    packages, from ``TaskSystem`` or ``ConstraintSystem``; it is concrete when no class
    of the packages derives from it."""
    bases: dict[str, set[str]] = {}
    module_of: dict[str, str] = {}
    for package in ("tasks", "constraints"):
        for path in sorted((LIBRARY / package).glob("*.py")):
            for node in ast.parse(path.read_text()).body:
                if isinstance(node, ast.ClassDef):
                    bases[node.name] = {b.id for b in node.bases if isinstance(b, ast.Name)}
                    module_of[node.name] = f"{package}/{path.name}"

    def is_system(name, seen=()):
        if name in ("TaskSystem", "ConstraintSystem"):
            return True
        return any(b not in seen and is_system(b, (*seen, name)) for b in bases.get(name, ()))

    derived = {b for parents in bases.values() for b in parents}
    return {name: module_of[name] for name in bases if is_system(name) and name not in derived}


def test_every_type_module_on_disk_is_registered_read_and_built(icub_plant):
    """The oracle is the source tree: every concrete system class in ocra_drake/tasks and
    ocra_drake/constraints is the system of exactly one registered type, whose example
    the reader reads and the server builds into an instance of that class; and every
    registered type's system is one of them.

    Broken by: a type module whose registration is removed (the registry, the reader and
    the server then agree with each other and all miss the type)."""
    on_disk = system_classes_on_disk()
    assert len(on_disk) >= 15  # 9 tasks, 2 contacts, 4 constraints at least
    by_system = {}
    for info in registry.types():
        by_system.setdefault(info.system.__name__, []).append(info)
        path = Path(inspect.getsourcefile(info.system)).resolve()
        assert path.parent.parent == LIBRARY, info.name
        assert on_disk.get(info.system.__name__) == f"{path.parent.name}/{path.name}", info.name
    missing = sorted(set(on_disk) - set(by_system))
    assert not missing, f"system classes on disk without a registered type: {missing}"
    for name, infos in by_system.items():
        assert len(infos) == 1, f"{name} is the system of {[i.name for i in infos]}"
        (info,) = infos
        taskset = parse_taskset_string(
            f"<tasks>{info.example_xml}{'' if info.kind is Kind.TASK else POSTURE}</tasks>",
            file=f"{info.name}.xml",
        )
        spec = taskset.tasks[0]
        assert spec.type == info.name
        assert type(taskset.configs[0]) is info.config
        wbc = WholeBodyController(plant=icub_plant, taskset=taskset)
        systems = {**wbc.tasks, **wbc.contacts, **wbc.constraints}
        assert type(systems[spec.name]).__name__ == name


def test_unknown_types_are_refused_with_the_registered_choices():
    with pytest.raises(TaskSetError) as info:
        parse_taskset_string('<task name="x" type="Bogus"/>', file="b.xml")
    message = str(info.value)
    for name in registry.type_names((Kind.TASK, Kind.CONTACT)):
        assert name in message


def _string_literals(path: Path) -> list[str]:
    values = []
    tokens = tokenize.generate_tokens(io.StringIO(path.read_text()).readline)
    for token in tokens:
        if token.type == tokenize.STRING and not token.string.lstrip("rbuRBU").startswith(
            ('"""', "'''")
        ):
            try:
                values.append(ast.literal_eval(token.string))
            except (ValueError, SyntaxError):
                continue  # an f-string: not a plain literal
    return values


def test_each_type_name_is_written_once_in_the_library():
    literals = [v for path in LIBRARY.rglob("*.py") for v in _string_literals(path)]
    for info in registry.types():
        for name in (info.name, *info.aliases):
            assert literals.count(name) == 1, f"{name!r} is written {literals.count(name)} times"


def test_readme_table_of_types_is_the_registry_table():
    text = README.read_text()
    match = re.search(r"<!-- TYPES BEGIN -->\n(.*?)\n<!-- TYPES END -->", text, re.DOTALL)
    assert match, "README.md lacks the <!-- TYPES BEGIN/END --> markers"
    assert match.group(1) == registry.markdown_table(), (
        "README.md's table of types is out of date: regenerate it with "
        "'python -m ocra_drake.registry'"
    )


def test_reserved_names_come_from_the_default_constraints():
    reserved = registry.reserved_names()
    for info in registry.types():
        if info.kind is Kind.CONSTRAINT and info.default:
            assert info.name in reserved
    with pytest.raises(TaskSetError, match="reserved"):
        parse_taskset_string(
            f'<task name="{reserved[-1]}" type="CoM"><params kp="1"/></task>', file="r.xml"
        )
