"""Task sets that lint: the validator checks each file on its own against the robot it
names, reports every error of a file in one run, and refuses what the simulation refuses;
``python -m ocra_drake.registry TYPE`` documents a type (docs/drake_users.md)."""

from __future__ import annotations

import dataclasses

import pytest
from utils import STANDING, TASKSETS

from ocra_drake import registry
from ocra_drake.exceptions import InvalidInputError, TaskSetError, TaskSetErrors
from ocra_drake.taskset import parse_taskset_string, read_taskset
from ocra_drake.taskset.__main__ import main

THREE_ERRORS = """<taskSet>
  <task name="ComTask" type="CoM">
    <params kp="10" weigth="1"/>
  </task>
  <task name="Torso" type="Orientation">
    <segment>torso</segment>
    <params kp="-1"/>
  </task>
  <task name="Hand" type="Cartesian">
    <segment>l_hand</segment>
    <params kp="10" axes="XYW"/>
  </task>
</taskSet>
"""


def test_the_shipped_files_pass_each_against_the_robot_it_names(capsys):
    """Broken by: the files merged into one task set (duplicate names), or arm_reach.xml
    checked against iCub (its 'tool' frame is not iCub's)."""
    files = sorted(str(p) for p in TASKSETS.glob("*.xml"))
    assert len(files) >= 10 and any(f.endswith("arm_reach.xml") for f in files)
    assert main(files) == 0
    out = capsys.readouterr().out
    for file in files:
        assert f"{file}:" in out
    assert read_taskset(TASKSETS / "arm_reach.xml").robot == ("arm/arm.urdf", True)
    assert read_taskset(STANDING).robot is None


def test_robot_file_and_fixed_base_options(capsys):
    arm = str(TASKSETS / "arm_reach.xml")
    assert main([arm, "--robot", "models/arm/arm.urdf", "--fixed-base"]) == 0
    assert main([arm, "--robot", "icub"]) == 1
    assert "unknown segment 'tool'" in capsys.readouterr().err
    assert main([arm, "--robot", "nowhere.urdf"]) == 2
    assert "no such model file" in capsys.readouterr().err
    assert main([str(STANDING), "--fixed-base"]) == 2


def test_a_file_with_three_errors_reports_all_three_with_their_lines(tmp_path, capsys):
    """Broken by: the reader stopping at the first refused entry."""
    path = tmp_path / "three.xml"
    path.write_text(THREE_ERRORS)
    assert main(["--robot", "none", str(path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3, err
    assert err[0].startswith(f"{path}:3: task 'ComTask'") and "did you mean 'weight'" in err[0]
    assert err[1].startswith(f"{path}:7: task 'Torso'") and "kp='-1'" in err[1]
    assert err[2].startswith(f"{path}:11: task 'Hand'") and "'W' not an axis" in err[2]
    with pytest.raises(TaskSetErrors) as info:
        parse_taskset_string(THREE_ERRORS, file="t.xml")
    assert [e.line for e in info.value.errors] == [3, 7, 11]
    assert info.value.line == 3 and isinstance(info.value, TaskSetError)


def test_each_file_is_a_task_set_of_its_own(tmp_path, capsys):
    """Two files with the same task names pass one run (read together they clash)."""
    copy = tmp_path / "copy.xml"
    copy.write_text(STANDING.read_text())
    assert main(["--robot", "none", str(STANDING), str(copy)]) == 0
    with pytest.raises(TaskSetError, match="duplicate task name"):
        read_taskset(STANDING, copy)
    bad = tmp_path / "bad.xml"
    bad.write_text(THREE_ERRORS)
    assert main(["--robot", "none", str(bad), str(STANDING)]) == 1  # one bad, one good
    captured = capsys.readouterr()
    assert f"{STANDING}:" in captured.out and str(bad) in captured.err


def test_the_validator_finishes_quickly_on_a_huge_file(tmp_path, capsys):
    """A file of many thousands of tasks is refused by its size or its entry count at
    once, not read for minutes."""
    import time

    task = '<task name="t{}" type="CoM"><params kp="1"/></task>\n'
    path = tmp_path / "huge.xml"
    path.write_text("<taskSet>\n" + "".join(task.format(i) for i in range(60000)) + "</taskSet>")
    start = time.perf_counter()
    assert main(["--robot", "none", str(path)]) == 1
    assert time.perf_counter() - start < 30.0
    assert capsys.readouterr().err


def test_the_simulation_refuses_what_the_validator_refuses(tmp_path):
    """A misspelled attribute, and a task set naming another robot than the scenario's.

    Broken by: the simulation reading the file by another path than the validator's."""
    from ocra_drake.sim.run import build_simulation
    from ocra_drake.sim.scenario import SimScenario

    bad = tmp_path / "bad.xml"
    bad.write_text(STANDING.read_text().replace('kp="60"', 'kp="60" weigth="2"', 1))
    assert 'weigth="2"' in bad.read_text()
    with pytest.raises(TaskSetError, match="did you mean 'weight'"):
        build_simulation(SimScenario(taskset=[str(bad)]))
    with pytest.raises(InvalidInputError, match=r"names the robot 'arm/arm\.urdf'"):
        build_simulation(SimScenario(taskset=[str(TASKSETS / "arm_reach.xml")]))


@pytest.mark.parametrize("info", registry.types(), ids=lambda info: info.name)
def test_registry_command_prints_a_types_fields_units_defaults_and_example(info, capsys):
    """Broken by: a field missing from the description, or the example not printed."""
    assert registry.main([info.name]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{info.name} ({info.kind.value}): {info.summary}")
    for field in dataclasses.fields(info.config):
        if field.name not in ("source", "lines"):
            assert f"  {field.name} = " in out, field.name
    assert info.example_xml.strip() in out


def test_registry_command_units_and_unknown_type(capsys):
    assert registry.main(["CoM"]) == 0
    out = capsys.readouterr().out
    assert "kp (number >= 0, 1/s²) -> kp" in out and "  kp = None" in out
    assert registry.main(["Pos"]) == 2
    assert "did you mean 'Pose'?" in capsys.readouterr().err
