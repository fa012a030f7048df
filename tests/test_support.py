"""The support check: a CoM target outside the support polygon is warned about."""

from __future__ import annotations

import math

import pytest
from utils import TASKSETS

from ocra_drake.support import distance_to_convex_hull
from ocra_drake.taskset import parse_taskset_string
from ocra_drake.taskset.__main__ import check_controller, check_files, main

SQUARE = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.5, 0.5)]


@pytest.mark.parametrize(
    ("point", "distance"),
    [
        ((0.5, 0.5), 0.0),
        ((0.999, 0.001), 0.0),
        ((2.0, 0.5), 1.0),
        ((-0.3, 0.2), 0.3),
        ((2.0, 2.0), math.sqrt(2.0)),
    ],
)
def test_distance_to_the_convex_hull_of_a_square(point, distance):
    assert distance_to_convex_hull(SQUARE, point) == pytest.approx(distance, abs=1e-6)


def test_a_single_support_point_is_its_own_hull():
    assert distance_to_convex_hull([(1.0, 2.0)], (4.0, 6.0)) == pytest.approx(5.0, abs=1e-6)


def test_the_validator_warns_about_a_com_target_outside_the_feet(icub_plant, capsys):
    path = TASKSETS / "standing_com_outside.xml"
    _, messages = check_files([path], plant=icub_plant)
    (message,) = [m for m in messages if "support polygon" in m]
    line = next(
        i for i, text in enumerate(path.read_text().splitlines(), 1) if 'name="ComTask"' in text
    )
    assert message.startswith(f"{path}:{line}: warning: task 'ComTask'")
    # 31 cm to the side of a CoM between the feet (soles ±~7 cm): about 22 cm outside.
    distance = float(message.split(" m is ")[1].split(" m outside")[0])
    assert 0.15 < distance < 0.3
    # The command prints it and still accepts the file (a client may move the feet).
    assert main([str(path)]) == 0
    assert "outside the support polygon" in capsys.readouterr().err


@pytest.mark.parametrize("taskset", ["standing.xml", "shift_and_reach.xml", "hierarchy.xml"])
def test_targets_over_the_feet_are_not_warned_about(icub_plant, taskset):
    _, messages = check_files([TASKSETS / taskset], plant=icub_plant)
    assert not [m for m in messages if "support polygon" in m]


def test_a_com_target_just_beside_the_feet_is_warned_and_one_inside_is_not(icub_plant):
    text = (TASKSETS / "standing.xml").read_text()
    for offset, warned in ((0.02, False), (-0.02, False), (0.15, True), (-0.15, True)):
        changed = text.replace(
            '<params kp="60" weight="1.0" axes="XYZ"/>',
            f'<params kp="60" weight="1.0" axes="XYZ"/><desired relative="true" y="{offset}"/>',
            1,
        )
        assert changed != text
        taskset = parse_taskset_string(changed, file="shifted.xml")
        messages = check_controller(taskset, icub_plant, 1e-3)
        assert bool([m for m in messages if "support polygon" in m]) == warned, offset
