"""The ``.. pydrake_system::`` block a term type's system documents (its own, or the nearest
base class's when its docstring points there) names exactly the ports the system declares.

The blocks had been copied into every task and constraint class and had drifted (none listed
the ``command`` output); one block per family now, and this test keeps each true."""

from __future__ import annotations

import re

import pytest
from utils import example_taskset

from ocra_drake import registry
from ocra_drake.server import WholeBodyController

_BLOCK = re.compile(r"\.\. pydrake_system::\n(?P<body>(?:\n| {8}.*\n)+)")


def documented_ports(cls) -> tuple[type, set[str], set[str]]:
    """(the class whose docstring has the block, its input port names, its output port names),
    from the nearest class in ``cls``'s method resolution order that has one."""
    for owner in cls.__mro__:
        match = _BLOCK.search(owner.__doc__ or "")
        if match:
            break
    else:
        raise AssertionError(f"{cls.__name__} and its bases document no pydrake_system block")
    ports = {"input_ports": set(), "output_ports": set()}
    section = None
    for line in match.group("body").splitlines():
        line = line.strip()
        if line.endswith(":") and line[:-1] in ports:
            section = line[:-1]
        elif line.startswith("- ") and section:
            ports[section].add(line[2:].split(" (", 1)[0])
    return owner, ports["input_ports"], ports["output_ports"]


def declared_ports(system) -> tuple[set[str], set[str]]:
    inputs = {system.get_input_port(i).get_name() for i in range(system.num_input_ports())}
    outputs = {system.get_output_port(i).get_name() for i in range(system.num_output_ports())}
    return inputs, outputs


@pytest.mark.parametrize("info", registry.types(), ids=lambda info: info.name)
def test_each_type_documents_the_ports_its_system_declares(icub_plant, info):
    wbc = WholeBodyController(plant=icub_plant, taskset=example_taskset(info))
    systems = [*wbc.tasks.values(), *wbc.contacts.values(), *wbc.constraints.values()]
    system = next(s for s in systems if type(s) is info.system)
    owner, inputs, outputs = documented_ports(info.system)
    assert (inputs, outputs) == declared_ports(system), (
        f"{info.name}: {owner.__name__}'s pydrake_system block lists inputs {sorted(inputs)} "
        f"and outputs {sorted(outputs)}; {type(system).__name__} declares "
        f"{[sorted(p) for p in declared_ports(system)]}"
    )
