"""Configurations check their values when made, naming the file and line when the
entry was read from a task set, so that the reader refuses what the controller cannot run."""

from __future__ import annotations

import numpy as np
import pytest

from ocra_drake.config import MAX_WEIGHT
from ocra_drake.constraints.point_contact import PointContactConfig
from ocra_drake.exceptions import ConfigError, TaskSetError
from ocra_drake.tasks.com import ComTaskConfig
from ocra_drake.tasks.orientation import OrientationTaskConfig
from ocra_drake.taskset import parse_taskset_string

CONTACT = '<task name="c" type="PointContact">\n<segment>l_sole</segment>\n'


def refused(text: str) -> TaskSetError:
    with pytest.raises(TaskSetError) as info:
        parse_taskset_string(text, file="bad.xml")
    return info.value


@pytest.mark.parametrize(
    ("text", "line", "fragment"),
    [
        ('<task name="t" type="CoM">\n<params weight="1"/>\n</task>', 1, "kp is required"),
        ('<task name="t" type="CoM">\n<params kp="６０"/>\n</task>', 2, "is not a number"),
        ('<task name="t" type="CoM">\n<params kp="1" weight="1e160"/>\n</task>', 2, "weight"),
        (CONTACT + '<params mu="0"/>\n</task>', 3, "must be > 0"),
        (CONTACT + '<params margin="1e6"/>\n</task>', 3, "margin"),
        ('<task name="t" type="Orientation"><segment>torso</segment>\n<params kp="1"/>\n'
         '<desired qw="0" qx="0" qy="0" qz="0"/></task>', 3, "zero"),
    ],
)  # fmt: skip
def test_bad_values_are_refused_with_file_and_line(text, line, fragment):
    err = refused(text)
    assert str(err).startswith(f"bad.xml:{line}: task "), str(err)
    assert fragment in str(err)


def test_a_huge_quaternion_component_is_normalized_not_overflowed():
    text = CONTACT + '<offset x="0" y="0" z="0" qw="1e308" qx="1e308" qy="0" qz="0"/>\n</task>'
    try:
        config = parse_taskset_string(text, file="q.xml").configs[0]
    except TaskSetError as e:  # refusing it is fine too, with the line
        assert str(e).startswith("q.xml:3:")
        return
    np.testing.assert_allclose(config.quaternion_FC, [2**-0.5, 2**-0.5, 0, 0])


def test_configurations_made_in_python_name_the_field():
    with pytest.raises(ConfigError, match=r"task 'c': kp=-1.0: must be finite, >= 0") as info:
        ComTaskConfig(name="c", kp=-1.0)
    assert info.value.field == "kp" and info.value.file is None
    with pytest.raises(ConfigError, match="weight"):
        ComTaskConfig(name="c", kp=1.0, weight=10 * MAX_WEIGHT)
    with pytest.raises(ConfigError, match="axes='XW'"):
        from ocra_drake.model import RobotModel
        from ocra_drake.robots.icub import make_icub_control_plant
        from ocra_drake.tasks.com import ComTask

        ComTask(model=RobotModel(make_icub_control_plant()), name="c", kp=1.0, axes="XW")
    with pytest.raises(ConfigError, match=r"friction_cone='cone'.*linear.*exact"):
        PointContactConfig(name="p", frame="l_sole", friction_cone="cone")
    with pytest.raises(ConfigError, match="frame"):
        OrientationTaskConfig(name="o", kp=1.0)


def test_sequences_are_stored_as_tuples_of_floats():
    config = ComTaskConfig(name="c", kp=[1, 2, 3], desired=np.array([0.1, np.nan, 0.5]))
    assert config.kp == (1.0, 2.0, 3.0)
    assert isinstance(config.desired, tuple) and np.isnan(config.desired[1])
