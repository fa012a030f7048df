"""Task configs and task sets in YAML through Drake's yaml_load_typed / yaml_dump_typed
(docs/drake_users.md)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from utils import STANDING, moving

from ocra_drake import registry
from ocra_drake.config_yaml import (
    dump_config,
    dump_taskset,
    from_schema,
    load_config,
    to_schema,
    yaml_schema,
)
from ocra_drake.exceptions import ConfigError, InvalidInputError
from ocra_drake.robots.icub import icub_standing_positions
from ocra_drake.server import WholeBodyController
from ocra_drake.taskset import parse_taskset_string, read_taskset


def _same(a, b) -> bool:
    """Equal configurations, NaN equal to NaN (a relative desired value's free rows)."""
    if type(a) is not type(b):
        return False
    for field in dataclasses.fields(a):
        if not field.compare:
            continue
        x, y = getattr(a, field.name), getattr(b, field.name)
        if isinstance(x, tuple) and x and isinstance(x[0], float):
            if not np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True):
                return False
        elif x != y:
            return False
    return True


@pytest.mark.parametrize("info", registry.types(), ids=lambda info: info.name)
def test_every_registered_config_round_trips_through_drakes_yaml(info):
    """Each type's example config, dumped by yaml_dump_typed and loaded by yaml_load_typed
    with its schema, is the same config.

    Broken by: a field of a new type whose hint the schema does not map (Drake's
    loader raises), or a tuple field loaded as a list (the config's check refuses it or
    the two differ)."""
    taskset = parse_taskset_string(f"<tasks>{info.example_xml}</tasks>", file=f"{info.name}.xml")
    config = taskset.configs[0]
    text = yaml_dump_typed(to_schema(config))
    again = from_schema(yaml_load_typed(schema=yaml_schema(info.config), data=text))
    assert _same(again, config), (config, again)
    assert _same(load_config(dump_config(config), info.config), config)
    assert yaml_schema(info.config).__name__ == info.config.__name__  # the YAML tag


def test_yaml_refuses_unknown_keys_and_bad_values():
    from ocra_drake.tasks.com import ComTaskConfig

    with pytest.raises(ConfigError, match="weigth"):
        load_config("name: com\nkp: 10.0\nweigth: 2.0\n", ComTaskConfig)
    with pytest.raises(ConfigError, match="kp"):
        load_config("name: com\nkp: -10.0\n", ComTaskConfig)
    with pytest.raises(InvalidInputError, match="mixed"):
        read_taskset(STANDING, "x.yaml")


def test_standing_written_as_yaml_gives_the_same_torques(icub_plant, tmp_path):
    """standing.xml dumped to YAML and read back builds a controller whose tick is the
    XML's to the bit.

    Broken by: an entry or a field lost on the way (other torques)."""
    xml = read_taskset(STANDING)
    path = tmp_path / "standing.yaml"
    path.write_text(dump_taskset(xml.configs))
    assert "!ComTaskConfig" in path.read_text()
    yaml = read_taskset(path)
    assert len(yaml.configs) == len(xml.configs)
    assert all(_same(a, b) for a, b in zip(xml.configs, yaml.configs, strict=True))
    x = moving(icub_plant, icub_standing_positions(icub_plant), seed=2)
    torques = []
    for taskset in (xml, yaml):
        wbc = WholeBodyController(plant=icub_plant, taskset=taskset)
        context = wbc.CreateDefaultContext()
        wbc.estimated_state_input.FixValue(context, x)
        torques.append(wbc.tick(context).actuation)
    assert np.abs(torques[0]).max() > 1.0
    np.testing.assert_array_equal(torques[0], torques[1])
    assert WholeBodyController(plant=icub_plant, taskset=yaml).get_name().endswith("_standing")
