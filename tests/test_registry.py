"""The type registry is the one source of the library's types: what is registered, what
the task-set reader accepts and what the server builds are the same set, each type name
is written once in the library, and the README's table comes from the registry."""

from __future__ import annotations

import ast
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


def test_every_registered_type_is_read_and_built(icub_plant):
    read, built = set(), set()
    for info in registry.types():
        taskset = parse_taskset_string(
            f"<tasks>{info.example_xml}{'' if info.kind is Kind.TASK else POSTURE}</tasks>",
            file=f"{info.name}.xml",
        )
        spec = taskset.tasks[0]
        read.add(spec.type)
        assert type(taskset.configs[0]) is info.config
        wbc = WholeBodyController(plant=icub_plant, taskset=taskset)
        systems = {**wbc.tasks, **wbc.contacts, **wbc.constraints}
        built.add(registry.type_of_system(systems[spec.name]).name)
    assert read == built == set(registry.type_names())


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
