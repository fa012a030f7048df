"""Tests of the task-set reader (ocra_drake.taskset) and its command line."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from ocra_drake import registry
from ocra_drake.exceptions import ConfigError
from ocra_drake.taskset import (
    Desired,
    JointSpec,
    SourceLocation,
    TaskSet,
    TaskSetError,
    TaskSpec,
    parse_taskset_string,
    read_taskset,
    robot_names,
    validate_taskset,
)
from ocra_drake.taskset.__main__ import main


def parse(text, **kwargs) -> TaskSet:
    """Parses without making configurations: these tests are about what files say."""
    return parse_taskset_string(text, check_values=False, **kwargs)


def read(*paths, **kwargs) -> TaskSet:
    return read_taskset(*paths, check_values=False, **kwargs)


DATA = Path(__file__).parent / "data" / "tasksets"
OCRA_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "ocra-tasksets"
OCRA_FILES = sorted(OCRA_DIR.glob("*.xml")) if OCRA_DIR.is_dir() else []

FRAMES = ("l_hand", "l_sole", "r_hand", "r_sole", "root_link", "head")
JOINTS = ("l_hip_pitch", "l_knee", "r_hip_pitch", "r_knee", "torso_yaw")


def line_of(text: str, needle: str, nth: int = 0) -> int:
    """1-based line of the nth line of ``text`` that contains ``needle``."""
    hits = [i + 1 for i, line in enumerate(text.splitlines()) if needle in line]
    assert len(hits) > nth, f"{needle!r} not in the text"
    return hits[nth]


def file_line(path: Path, needle: str, nth: int = 0) -> int:
    return line_of(path.read_bytes().decode("latin-1"), needle, nth)


def parse_error(text: str, **names) -> TaskSetError:
    with pytest.raises(TaskSetError) as info:
        parse(text, file="errors.xml", **names)
    return info.value


def assert_error(err: TaskSetError, line: int, task: str | None, *fragments: str) -> None:
    message = str(err)
    assert message.startswith(f"errors.xml:{line}:"), message
    assert err.file == "errors.xml"
    assert err.line == line
    assert err.task == task
    if task is not None:
        assert f"task {task!r}:" in message
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"


@pytest.fixture(scope="module")
def icub():
    """(frames, joints) of ocra_drake's iCub model."""
    from ocra_drake.taskset.__main__ import icub_names

    return icub_names()


# --------------------------------------------------------------------------
# Accepted forms
# --------------------------------------------------------------------------


def test_no_root_file_with_text_and_attribute_values():
    path = DATA / "noroot.xml"
    ts = read(path, frames=FRAMES, joints=JOINTS)
    assert isinstance(ts, TaskSet)
    assert ts.files == (str(path),)
    assert [t.name for t in ts] == [
        "Com", "HandAttr", "HandText", "Head", "Heel", "Toe", "Posture",
    ]  # fmt: skip
    for spec in ts:
        assert spec.source.file == str(path)
        assert spec.source.line == file_line(path, f'name="{spec.name}"')
        assert spec.legacy_type is None
        assert spec.warnings == ()

    com = ts.by_name("Com")
    assert (com.type, com.kp, com.kd, com.weight, com.axes) == ("CoM", 25.0, None, 2.0, "XY")
    assert com.segment is None and com.desired is None and com.hierarchy_level == 0

    attr = ts.by_name("HandAttr")
    assert attr.type == "Cartesian"  # written "cartesian"
    assert attr.segment == "r_hand"  # written " r_hand "
    assert (attr.kp, attr.kd, attr.weight, attr.axes) == (16.0, 8.0, 0.5, None)
    np.testing.assert_array_equal(attr.offset.position, [0.03, 0.0, -0.01])  # padded " 0.03"
    assert attr.offset.quaternion is None
    np.testing.assert_array_equal(attr.desired.values, [0.3, -0.1, 0.8])
    assert attr.desired.relative is False

    text = ts.by_name("HandText")
    np.testing.assert_array_equal(text.offset.position, [0.01, 0.02, 0.03])
    assert text.offset.quaternion is None
    np.testing.assert_array_equal(text.desired.values, [0.25, 0.15, 0.75])
    assert text.axes == "Z" and text.weight is None

    head = ts.by_name("Head")
    assert head.type == "Orientation"  # written "ORIENTATION"
    np.testing.assert_array_equal(head.desired.values, [0.5, 0.5, -0.5, 0.5])  # w x y z

    heel = ts.by_name("Heel")
    assert (heel.type, heel.segment, heel.params.get("mu"), heel.params.get("margin")) == (
        "PointContact",
        "l_sole",
        0.7,
        0.01,
    )
    np.testing.assert_array_equal(heel.offset.position, [-0.03, 0.01, 0.0])  # z missing → 0
    np.testing.assert_array_equal(heel.offset.quaternion, [0.0, 1.0, 0.0, 0.0])

    toe = ts.by_name("Toe")  # 7 numbers: x y z qw qx qy qz
    np.testing.assert_array_equal(toe.offset.position, [0.08, 0.0, 0.0])
    np.testing.assert_array_equal(toe.offset.quaternion, [0.0, 0.0, 0.0, 1.0])
    assert "margin" not in toe.params

    posture = ts.by_name("Posture")
    assert posture.type == "FullPosture" and posture.desired is None
    assert posture.joints == (
        JointSpec(name="l_knee", desired=-0.4, weight=0.2),
        JointSpec(name="r_knee", weight=0.2),
    )
    assert posture.joint_weights is None
    assert [t.name for t in ts.contacts] == ["Heel", "Toe"]


def test_root_element_latin1_pose_partial_posture_relative():
    path = DATA / "rooted.xml"
    assert "café".encode("latin-1") in path.read_bytes()  # really Latin-1 encoded
    ts = read(str(path), frames=FRAMES, joints=[*(f"j{i}" for i in range(20)), "torso_yaw"])
    assert [t.name for t in ts] == ["Waist", "Arms", "Nudge", "Torso"]
    for spec in ts:
        assert spec.source.line == file_line(path, f'name="{spec.name}"')

    waist = ts.by_name("Waist")
    assert waist.type == "Pose"
    assert waist.hierarchy_level == 1
    np.testing.assert_array_equal(waist.offset.quaternion, [1.0, 0.0, 0.0, 0.0])  # qw=2
    assert len(waist.warnings) == 1
    assert waist.warnings[0].startswith(f"{path}:{file_line(path, 'qw=')}: warning: task 'Waist'")
    assert "normalized" in waist.warnings[0]
    np.testing.assert_array_equal(waist.desired.values, [0, 0, 0.6, 1, 0, 0, 0])

    arms = ts.by_name("Arms")
    assert arms.type == "PartialPosture"
    assert arms.joints == (JointSpec(index=12), JointSpec(index=13), JointSpec(index=14))
    np.testing.assert_array_equal(arms.desired.values, [0.1, -0.1, 0.0])
    assert arms.desired.relative is True
    np.testing.assert_array_equal(arms.joint_weights, [1.0, 0.5, 0.25])

    nudge = ts.by_name("Nudge")
    assert nudge.desired.relative is True
    np.testing.assert_array_equal(nudge.desired.values, [math.nan, 0.02, math.nan])

    torso = ts.by_name("Torso")
    assert torso.joints == (
        JointSpec(index=6, desired=0.1),
        JointSpec(name="torso_yaw", weight=0.5),
    )
    assert torso.desired is None


def test_legacy_names_and_contact_set_expansion():
    path = DATA / "legacy.xml"
    ts = read(path)
    assert [t.name for t in ts] == [
        "Stance_0", "Stance_1", "Stance_2", "OneFoot",
        "Waist", "Reach", "Gaze", "Balance", "Rest", "Neck",
    ]  # fmt: skip
    types = {t.name: (t.type, t.legacy_type) for t in ts}
    assert types["Stance_0"] == ("PointContact", "ContactSetTaskManager")
    assert types["OneFoot"] == ("PointContact", "contacttaskmanager")  # spelling kept
    assert types["Waist"] == ("Pose", "SegPoseTaskManager")
    assert types["Reach"] == ("Cartesian", "SegCartesianTaskManager")
    assert types["Gaze"] == ("Orientation", "SegOrientationTaskManager")
    assert types["Balance"] == ("CoM", "CoMTaskManager")
    assert types["Rest"] == ("FullPosture", "FullPostureTaskManager")
    assert types["Neck"] == ("PartialPosture", "PartialPostureTaskManager")

    # One PointContact per <offset>/<contactOffset>, each at its own line.
    stance = [ts.by_name(f"Stance_{i}") for i in range(3)]
    assert [s.source.line for s in stance] == [
        file_line(path, '<offset x="0.05" y="0.01"/>'),
        file_line(path, "<contactOffset>"),
        file_line(path, 'y="-0.01"'),
    ]
    for s in stance:
        assert (s.segment, s.params["mu"], s.params["margin"]) == ("r_sole", 0.9, 0.02)
        assert len(s.warnings) == 1 and "usesYarp" in s.warnings[0]
        assert s.warnings[0].startswith(f"{path}:{file_line(path, 'usesYarp')}: warning:")
    np.testing.assert_array_equal(stance[0].offset.position, [0.05, 0.01, 0.0])
    assert stance[0].offset.quaternion is None
    np.testing.assert_array_equal(stance[1].offset.position, [-0.03, 0.01, 0.0])
    np.testing.assert_array_equal(stance[2].offset.quaternion, [1.0, 0.0, 0.0, 0.0])

    one = ts.by_name("OneFoot")  # <contactPoint> is its offset, 7 numbers
    np.testing.assert_array_equal(one.offset.position, [0.01, 0.02, 0.0])
    np.testing.assert_array_equal(one.offset.quaternion, [1.0, 0.0, 0.0, 0.0])

    waist = ts.by_name("Waist")
    assert waist.axes == "XYZ"  # "XYZR": the R is ignored with a warning
    assert any("OCRA's 'R' ignored" in w for w in waist.warnings)
    values = waist.desired.values  # x given, y z missing → NaN; qz given, qw → 1
    assert values[0] == 0.1 and np.isnan(values[1:3]).all()
    np.testing.assert_allclose(values[3:], [1 / math.sqrt(2), 0, 0, 1 / math.sqrt(2)])

    gaze = ts.by_name("Gaze")
    q = gaze.desired.values
    assert math.isclose(np.linalg.norm(q), 1.0)
    np.testing.assert_allclose(q, np.array([0.9, 0, 0, 0.2]) / math.hypot(0.9, 0.2))
    assert any("normalized" in w for w in gaze.warnings)
    assert ts.by_name("Neck").joints == (JointSpec(index=9), JointSpec(index=10))


def test_legacy_type_table_covers_ocra_names():
    assert set(registry.legacy_names().values()) <= set(registry.type_names())
    for legacy, current in registry.legacy_names().items():
        body = ""
        if current in ("Cartesian", "Orientation", "Pose"):
            body = "<segment>l_hand</segment>"
        if current == "PointContact":
            body = "<segment>l_sole</segment><offset>0 0 0</offset>"
        if current == "PartialPosture":
            body = "<jointIndexes>0</jointIndexes>"
        ts = parse(f'<task name="t" type="{legacy.upper()}">{body}</task>')
        spec = ts.tasks[0]
        assert spec.type == current and spec.legacy_type == legacy.upper()


@pytest.mark.parametrize(
    "written, stored, warns",
    [("XYZ", "XYZ", False), ("zyx", "XYZ", False), ("yX", "XY", False), ("XXz", "XZ", False),
     ("XYZR", "XYZ", True), ("z r", "Z", True)],
)  # fmt: skip
def test_axes_normalization(written, stored, warns):
    text = f'<task name="c" type="CoM"><params axes="{written}"/></task>'
    spec = parse(text).tasks[0]
    assert spec.axes == stored
    assert bool(spec.warnings) is warns
    if warns:
        assert spec.warnings[0].startswith("<string>:1: warning: task 'c':")


def test_absent_values_are_none():
    spec = parse('<task name="c" type="CoM"/>').tasks[0]
    assert (spec.kp, spec.kd, spec.weight, spec.axes) == (None,) * 4 and dict(spec.params) == {}
    assert spec.desired is None and spec.offset is None and spec.joints == ()
    spec = parse('<task name="c" type="CoM"><params kp="4"/></task>').tasks[0]
    assert spec.kp == 4.0 and spec.kd is None  # server: 2*sqrt(kp)


def test_bytes_and_declarations_and_comments_keep_lines():
    text = (
        '<?xml version="1.0"\n encoding="UTF-8" ?>\n'  # a declaration over two lines
        "<!-- a comment -->\n"
        '<task name="a" type="CoM"/>\n'
        "\n"
        '<task name="b" type="CoM"/>\n'
    )
    for given in (text, text.encode("utf-8"), b"\xef\xbb\xbf" + text.encode("utf-8")):
        ts = parse(given, file="x.xml")
        assert [(t.name, t.source.line) for t in ts] == [("a", 4), ("b", 6)]
        assert ts.files == ("x.xml",)
    utf16 = parse(text.replace("UTF-8", "UTF-16").encode("utf-16"))
    assert [t.source.line for t in utf16] == [4, 6]


def test_single_task_document_and_any_root_name():
    assert parse('<task name="a" type="CoM"/>').tasks[0].name == "a"
    for root in ("tasks", "taskSet"):
        ts = parse(f'<{root}>\n<task name="a" type="CoM"/>\n</{root}>')
        assert [(t.name, t.source.line) for t in ts] == [("a", 2)]


def test_joint_forms_by_name_index_and_weights():
    text = """<tasks>
<task name="p" type="PartialPosture">
  <jointIndexes>4 0</jointIndexes>
  <desired>0.5 -0.5</desired>
  <weights>2 3</weights>
</task>
<task name="q" type="PartialPosture">
  <joints><joint name="l_knee" des="0.3"/><joint index="2" weight="0.1"/></joints>
</task>
<task name="f" type="FullPosture">
  <desired>1 2 3 4 5</desired>
  <weights>1 1 1 1 2</weights>
</task>
</tasks>"""
    ts = parse(text, joints=JOINTS)
    p = ts.by_name("p")
    assert p.joints == (JointSpec(index=4), JointSpec(index=0))
    np.testing.assert_array_equal(p.desired.values, [0.5, -0.5])
    np.testing.assert_array_equal(p.joint_weights, [2.0, 3.0])
    assert ts.by_name("q").joints == (
        JointSpec(name="l_knee", desired=0.3),
        JointSpec(index=2, weight=0.1),
    )
    f = ts.by_name("f")
    np.testing.assert_array_equal(f.desired.values, [1, 2, 3, 4, 5])
    np.testing.assert_array_equal(f.joint_weights, [1, 1, 1, 1, 2])


def test_relative_desired_forms():
    text = """<tasks>
<task name="a" type="Cartesian"><segment>l_hand</segment>
  <desired relative="true" y="0.02"/></task>
<task name="b" type="CoM"><desired relative="TRUE">0 0 -0.05</desired></task>
<task name="c" type="CoM"><desired relative="false" z="0.5"/></task>
<task name="d" type="FullPosture"><desired relative="1">0.1 0.2</desired></task>
</tasks>"""
    ts = parse(text)
    a, b, c, d = ts.tasks
    assert a.desired.relative and b.desired.relative and d.desired.relative
    assert not c.desired.relative
    np.testing.assert_array_equal(a.desired.values, [math.nan, 0.02, math.nan])
    np.testing.assert_array_equal(b.desired.values, [0.0, 0.0, -0.05])
    np.testing.assert_array_equal(c.desired.values, [math.nan, math.nan, 0.5])
    np.testing.assert_array_equal(d.desired.values, [0.1, 0.2])
    assert isinstance(a.desired, Desired)


def test_warnings_for_ignored_things():
    text = """<task name="c" type="CoM">
  <params kp="1" usesYarp="true"/>
  <segment>l_hand</segment>
  <foo/>
</task>"""
    spec = parse(text, file="w.xml").tasks[0]
    assert spec.segment is None and spec.kp == 1.0
    joined = "\n".join(spec.warnings)
    assert "w.xml:2: warning: task 'c': OCRA's <params> attribute usesYarp=\"true\" ignored" in (
        joined
    )
    assert "w.xml:3: warning: task 'c': <segment> is not used by CoM tasks" in joined
    assert "w.xml:4: warning: task 'c': unknown element <foo> ignored" in joined


@pytest.mark.parametrize(
    ("element", "message"),
    [
        ('<task name="c" type="CoM" color="red"><params kp="1"/></task>',
         'w.xml:1: task \'c\': unknown <task> attribute color="red"; valid: name, type'),
        ('<task name="c" type="CoM"><params kp="1" weigth="2"/></task>',
         "weigth=\"2\" (did you mean 'weight'?); valid: kp, kd, weight, hierarchyLevel, "
         "transitionTime, active, axes"),
        ('<task name="c" type="CoM"><params kp="1" mu="0.5"/></task>',
         'unknown <params> attribute mu="0.5"; valid: kp, kd'),
        ('<task name="c" type="CoM"><params kp="1" axes="XYW"/></task>',
         "axes='XYW': 'W' not an axis; valid letters: X, Y, Z"),
        ('<task name="w" type="Pose"><segment>root_link</segment><offset y="0.1" fo="2"/>'
         '<params kp="1"/></task>', 'unknown <offset> attribute fo="2"; valid: x, y, z, qw'),
        ('<task name="w" type="Pose"><segment>root_link</segment><params kp="1"/>'
         '<desired x="0.5" qzz="1"/></task>', "qzz=\"1\" (did you mean 'qz'?)"),
        ('<task name="p" type="PartialPosture"><params kp="1"/>'
         '<joints><joint name="l_knee" dse="0.2"/></joints></task>',
         "unknown <joint> attribute dse=\"0.2\" (did you mean 'des'?)"),
    ],
)  # fmt: skip
def test_unknown_attributes_and_axis_letters_are_refused_with_the_closest_name(element, message):
    """Broken by: an unknown attribute or letter ignored with a warning (a misspelled
    weight would silently keep its default)."""
    with pytest.raises(TaskSetError) as info:
        parse(element, file="w.xml")
    assert message in str(info.value)


def test_several_files_in_order(tmp_path):
    (tmp_path / "a.xml").write_text('<task name="a" type="CoM"/>')
    (tmp_path / "b.xml").write_text('\n<task name="b" type="CoM"/>')
    ts = read(tmp_path / "a.xml", tmp_path / "b.xml")
    assert [(t.name, Path(t.source.file).name, t.source.line) for t in ts] == [
        ("a", "a.xml", 1),
        ("b", "b.xml", 2),
    ]
    assert [Path(f).name for f in ts.files] == ["a.xml", "b.xml"]


# --------------------------------------------------------------------------
# Refused files
# --------------------------------------------------------------------------


def test_error_not_well_formed():
    text = '<?xml version="1.0"?>\n<task name="a" type="CoM">\n  <params kp="1">\n</task>\n'
    err = parse_error(text)
    assert_error(err, 4, None, "not well-formed XML", "params")
    err = parse_error('<task name="a" type="CoM">\n<params/>\n')  # ends on line 3
    assert_error(err, 3, None, "not well-formed XML", "<task> (opened at line 1) is never closed")
    err = parse_error('<task name="a" type="CoM"/>\n</task>\n')
    assert_error(err, 2, None, "closing tag </task> without a matching start tag")


def test_error_task_without_name_or_type():
    assert_error(parse_error('\n<task type="CoM"/>'), 2, None, "<task> without a name")
    err = parse_error('<task name="x" type="CoM"/>\n<task name="  " type="CoM"/>')
    assert_error(err, 2, None, "<task> without a name")
    err = parse_error('\n\n<task name="a"/>')
    assert_error(err, 3, "a", "without a type", "Cartesian", "SegCartesianTaskManager")


def test_error_duplicate_names():
    err = parse_error('<task name="a" type="CoM"/>\n<task name="a" type="CoM"/>')
    assert_error(err, 2, "a", "duplicate task name 'a'", "first defined at errors.xml:1")
    # A ContactSet's generated names count too.
    text = """<task name="s_1" type="CoM"/>
<task name="s" type="ContactSetTaskManager">
  <segment>l_sole</segment>
  <offset>0 0 0</offset>
  <offset>1 0 0</offset>
</task>"""
    assert_error(parse_error(text), 5, "s_1", "first defined at errors.xml:1")


def test_error_duplicate_names_across_files(tmp_path):
    (tmp_path / "a.xml").write_text('<task name="a" type="CoM"/>')
    (tmp_path / "b.xml").write_text('\n\n<task name="a" type="CoM"/>')
    with pytest.raises(TaskSetError) as info:
        read(tmp_path / "a.xml", tmp_path / "b.xml")
    message = str(info.value)
    assert message.startswith(f"{tmp_path / 'b.xml'}:3: task 'a':")
    assert f"first defined at {tmp_path / 'a.xml'}:1" in message


def test_error_unknown_type_lists_valid_ones():
    from ocra_drake import registry

    err = parse_error('\n<task name="a" type="Cartesien"/>')
    assert_error(err, 2, "a", "unknown task type 'Cartesien'")
    kinds = (registry.Kind.TASK, registry.Kind.CONTACT)
    for info in registry.types():
        for name in (info.name, *info.aliases):
            assert (name in str(err)) is (info.kind in kinds), name
    err = parse_error('\n<task name="a" type="TorqueLimits"/>')
    assert_error(err, 2, "a", "TorqueLimits is a <constraint> type")
    err = parse_error('\n<constraint type="CoM"/>')
    assert_error(err, 2, "CoM", "unknown constraint type 'CoM' (CoM is a <task> type)")


@pytest.mark.parametrize(
    "element, bad",
    [('<params kp="1,5"/>', "'1,5'"), ('<params kd="fast"/>', "'fast'"),
     ('<params hierarchyLevel="1.5"/>', "'1.5'"), ("<desired>0.1 O.2 0.3</desired>", "'O.2'"),
     ('<offset x="1e"/>', "'1e'"), ('<desired x="0x10"/>', "'0x10'")],
)  # fmt: skip
def test_error_bad_number_shows_text(element, bad):
    text = f'<task name="n" type="CoM">\n\n  {element}\n</task>'
    if "offset" in element:
        text = text.replace("CoM", "Cartesian").replace("\n\n", "\n<segment>l_hand</segment>\n")
    err = parse_error(text)
    assert_error(err, 3, "n", bad)


@pytest.mark.parametrize(
    "task_type, element, fragments",
    [("PointContact", "<offset>1 2 3 4 5</offset>", ("5 numbers", "3 (x y z) or 7")),
     ("PointContact", "<contactPoint>1 2</contactPoint>", ("2 numbers", "3 (x y z) or 7")),
     ("Cartesian", "<desired>1 2</desired>", ("2 numbers", "3 (x y z)")),
     ("Orientation", "<desired>1 0 0</desired>", ("3 numbers", "4 (w x y z)")),
     ("Pose", "<desired>1 2 3</desired>", ("3 numbers", "7 (x y z qw qx qy qz)"))],
)  # fmt: skip
def test_error_wrong_number_of_values(task_type, element, fragments):
    text = f'<task name="w" type="{task_type}">\n<segment>l_sole</segment>\n{element}\n</task>'
    assert_error(parse_error(text), 3, "w", *fragments)


def test_error_wrong_number_of_posture_values():
    text = '<task name="p" type="PartialPosture">\n<jointIndexes>0 1</jointIndexes>\n'
    err = parse_error(text + "<desired>1 2 3</desired>\n</task>")
    assert_error(err, 3, "p", "3 numbers", "one per selected joint (2)")
    err = parse_error(text + "<weights>1</weights>\n</task>")
    assert_error(err, 3, "p", "1 numbers", "one per listed joint (2)")
    text = '<task name="f" type="FullPosture">\n<desired>1 2</desired>\n</task>'
    err = parse_error(text, joints=JOINTS)
    assert_error(err, 2, "f", "2 numbers", "one per robot joint (5", "0: l_hip_pitch")
    assert "4: torso_yaw" in str(err)
    text = '<task name="f" type="FullPosture">\n\n<weights>1</weights></task>'
    err = parse_error(text, joints=JOINTS)
    assert_error(err, 3, "f", "1 numbers", "one per robot joint (5")


@pytest.mark.parametrize("task_type", ["Cartesian", "Orientation", "Pose", "PointContact"])
def test_error_missing_segment(task_type):
    err = parse_error(f'<task name="s" type="CoM"/>\n<task name="m" type="{task_type}"/>')
    assert_error(err, 2, "m", f"a {task_type} task needs a <segment>")


def test_error_unknown_segment_lists_frames():
    text = '<task name="h" type="Cartesian">\n  <segment>l_hnd</segment>\n</task>'
    err = parse_error(text, frames=FRAMES)
    assert_error(err, 2, "h", "unknown segment 'l_hnd'", "close matches: l_hand")
    assert f"valid frames (6): {', '.join(sorted(FRAMES))}" in str(err)


def test_error_unknown_joint_name_or_index():
    text = '<task name="p" type="FullPosture"><joints>\n<joint name="l_kne"/>\n</joints></task>'
    err = parse_error(text, joints=JOINTS)
    assert_error(err, 2, "p", "unknown joint 'l_kne'", "close matches: l_knee")
    assert "valid joints (index: name): 0: l_hip_pitch, 1: l_knee, 2: r_hip_pitch" in str(err)
    text = '<task name="p" type="PartialPosture"><joints>\n\n<joint index="5"/></joints></task>'
    err = parse_error(text, joints=JOINTS)
    assert_error(err, 3, "p", "joint index 5 is out of range", "5 joints", "4: torso_yaw")
    text = '<task name="p" type="PartialPosture">\n<jointIndexes>0 9</jointIndexes></task>'
    assert_error(parse_error(text, joints=JOINTS), 2, "p", "joint index 9 is out of range")
    text = '<task name="p" type="PartialPosture"><joints>\n<joint index="1"/>\n'
    err = parse_error(text + '<joint name="l_knee"/></joints></task>', joints=JOINTS)
    assert_error(err, 3, "p", "'l_knee' (index 1) is listed twice")


@pytest.mark.parametrize("key", ["kp", "kd", "weight", "mu", "margin"])
@pytest.mark.parametrize(
    "value, fragment",
    [("-1", "must be ≥ 0"), ("inf", "is not a number"), ("nan", "is not a number"),
     ("1e999", "not a finite")],
)  # fmt: skip
def test_error_negative_or_non_finite_params(key, value, fragment):
    if key in ("mu", "margin"):
        text = (
            '<task name="g" type="PointContact"><segment>l_sole</segment>\n<offset>0 0 0</offset>'
        )
    else:
        text = '<task name="g" type="CoM">\n'
    if key == "mu" and value == "-1":
        fragment = "must be > 0"
    err = parse_error(text + f'\n<params {key}="{value}"/></task>')
    assert_error(err, 3, "g", f"{key}", repr(value), fragment)


def test_error_empty_taskset():
    err = parse_error('<?xml version="1.0"?>\n<!-- nothing -->\n')
    assert_error(err, 1, None, "empty", "no <task>")
    err = parse_error('<!-- c -->\n<tasks>\n<!-- <task name="a" type="CoM"/> -->\n</tasks>')
    assert_error(err, 2, None, "empty", "no <task>")
    assert_error(parse_error(""), 1, None, "no <task>")


def test_error_other_problems():
    cases = [
        ('<task name="a" type="CoM"/>\n<group/>', 2, None, "unexpected element <group>"),
        ('<task name="a" type="CoM"/>\n  stray\n<task name="b" type="CoM"/>', 2, None,
         "unexpected text 'stray'"),
        ('<tasks>\n<task name="a" type="CoM"/>\n\n  oops\n</tasks>', 4, None, "'oops'"),
        ('<task name="o" type="PointContact"><segment>l_sole</segment>\n<offset qw="0"/></task>',
         2, "o", "is zero"),
        ('<task name="o" type="Orientation"><segment>l_sole</segment>\n'
         '<desired relative="true">1 0 0 0</desired></task>', 2, "o",
         "not supported for Orientation"),
        ('<task name="o" type="CoM">\n<desired relative="yes" x="1"/></task>', 2, "o",
         "expected true or false"),
        ('<task name="o" type="Cartesian"><segment>l_hand</segment>\n<offset>1 2 3</offset>\n'
         "<offset>1 2 3</offset></task>", 3, "o", "only a ContactSetTaskManager has several"),
        ('<task name="o" type="Cartesian"><segment>l_hand</segment>\n<offset x="1">1 2 3</offset>'
         "</task>", 2, "o", "both text and attributes"),
        ('<task name="o" type="CoM">\n<params kp="1"/>\n<params kp="2"/></task>', 3, "o",
         "a second <params> (the first is at line 2)"),
        ('<task name="o" type="PartialPosture">\n</task>', 1, "o",
         "needs <joints> or <jointIndexes>"),
        ('<task name="o" type="ContactSetTaskManager">\n<segment>l_sole</segment></task>', 1, "o",
         "needs one <offset>"),
        ('<task name="o" type="Cartesian">\n<segment> </segment></task>', 2, "o",
         "empty <segment>"),
        ('<task name="o" type="CoM"><params axes="R"/></task>', 1, "o", "selects no axis"),
        ('<task name="o" type="PartialPosture"><joints>\n<joint name="a" index="1"/>'
         "</joints></task>", 2, "o", "exactly one of name"),
        ('<task name="o" type="PartialPosture">\n<joints><joint index="1" des="1"/></joints>\n'
         "<desired>1</desired></task>", 3, "o", "both give desired joint positions"),
    ]  # fmt: skip
    for text, line, task, fragment in cases:
        assert_error(parse_error(text), line, task, fragment)


def test_error_robot_checks_happen_while_reading_in_file_order():
    text = '<task name="a" type="Cartesian"><segment>nope</segment></task>\n<task name="a"/>'
    err = parse_error(text, frames=FRAMES)  # the first problem in the file is reported
    assert_error(err, 1, "a", "unknown segment 'nope'", "no close match")


def test_missing_file_raises_oserror(tmp_path):
    with pytest.raises(FileNotFoundError):
        read(tmp_path / "missing.xml")


# --------------------------------------------------------------------------
# validate_taskset
# --------------------------------------------------------------------------


def test_validate_taskset():
    ts = read(DATA / "noroot.xml")
    validate_taskset(ts, frames=FRAMES, joints=JOINTS)  # accepted
    validate_taskset(ts, frames=None, joints=None)
    with pytest.raises(TaskSetError) as info:
        validate_taskset(ts, frames=("l_hand",), joints=None)
    err = info.value
    assert err.task == "HandAttr" and err.line == ts.by_name("HandAttr").source.line
    assert "unknown segment 'r_hand'" in str(err) and "valid frames (1): l_hand" in str(err)
    with pytest.raises(TaskSetError) as info:
        validate_taskset(ts, frames=None, joints=("l_knee",))
    assert info.value.task == "Posture" and "unknown joint 'r_knee'" in str(info.value)
    assert "0: l_knee" in str(info.value)
    twice = TaskSet((*ts.tasks, ts.tasks[0]))
    with pytest.raises(TaskSetError, match="duplicate task name 'Com'"):
        validate_taskset(twice, frames=None, joints=None)
    spec = TaskSpec(name="f", type="FullPosture", source=ts.tasks[0].source,
                    desired=Desired(np.zeros(3)))  # fmt: skip
    with pytest.raises(TaskSetError, match="3 numbers; a FullPosture task needs one per robot"):
        validate_taskset(TaskSet((spec,)), frames=None, joints=JOINTS)


# --------------------------------------------------------------------------
# iCub names and OCRA's own files
# --------------------------------------------------------------------------


def test_robot_names_of_icub(icub):
    frames, joints = icub
    assert {"l_sole", "r_sole", "l_hand", "r_hand", "root_link"} <= set(frames)
    assert list(frames) == sorted(set(frames))
    assert {"l_knee", "r_knee", "torso_yaw", "l_elbow"} <= set(joints)
    assert len(set(joints)) == len(joints)
    assert not any("fixed_joint" in j or j == "root_link" for j in joints)
    read(DATA / "noroot.xml", frames=frames, joints=joints)


def test_robot_names_follow_joint_index_order():
    pytest.importorskip("pydrake")
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import PrismaticJoint, RevoluteJoint, SpatialInertia

    plant = MultibodyPlant(0.0)
    inertia = SpatialInertia.SolidSphereWithMass(1.0, 0.1)
    a = plant.AddRigidBody("a", inertia)
    b = plant.AddRigidBody("b", inertia)
    c = plant.AddRigidBody("c", inertia)
    plant.AddJoint(PrismaticJoint("slide", plant.world_frame(), a.body_frame(), [1, 0, 0]))
    plant.WeldFrames(a.body_frame(), b.body_frame())
    plant.AddJoint(RevoluteJoint("hinge", b.body_frame(), c.body_frame(), [0, 0, 1]))
    plant.Finalize()
    frames, joints = robot_names(plant)
    assert joints == ("slide", "hinge")
    assert {"world", "a", "b", "c"} <= set(frames)


@pytest.mark.parametrize(
    "path",
    OCRA_FILES or [pytest.param(None, marks=pytest.mark.skip(reason=f"no {OCRA_DIR}"))],
    ids=lambda p: p.name if p else "none",
)
def test_ocra_file_with_icub_names(path, icub):
    frames, joints = icub
    try:
        ts = read(path, frames=frames, joints=joints)
    except TaskSetError as e:
        assert re.match(rf"{re.escape(str(path))}:\d+: ", str(e)), str(e)
        assert e.line is not None and 1 <= e.line <= len(path.read_text().splitlines())
    else:
        assert len(ts) > 0
        for spec in ts:
            assert spec.source.file == str(path) and spec.source.line >= 1


@pytest.mark.parametrize(
    "path",
    OCRA_FILES or [pytest.param(None, marks=pytest.mark.skip(reason=f"no {OCRA_DIR}"))],
    ids=lambda p: p.name if p else "none",
)
def test_ocra_file_without_robot(path):
    """Without a robot to check against, only exampleTaskSyntax.xml is refused:
    its <contactPoint> has 5 numbers."""
    if path.name == "exampleTaskSyntax.xml":
        with pytest.raises(TaskSetError) as info:
            read(path)
        line = file_line(path, "<contactPoint>")
        assert str(info.value).startswith(f"{path}:{line}: task 'contactRightFoot':")
        assert "5 numbers" in str(info.value)
        return
    ts = read(path)
    lines = path.read_text().splitlines()
    assert len(ts) > 0
    for spec in ts:
        assert spec.type in registry.type_names()
        written = lines[spec.source.line - 1]
        if spec.legacy_type == "ContactSetTaskManager":
            assert "<offset" in written or "<contactOffset" in written
        else:
            assert f'name="{spec.name}"' in written


def test_ocra_contact_set_expansion():
    path = OCRA_DIR / "debug.xml"
    if not path.exists():
        pytest.skip(f"no {path}")
    ts = read(path)
    left = [t for t in ts if t.name.startswith("contactSetLeftFoot")]
    assert [t.name for t in left] == [f"contactSetLeftFoot_{i}" for i in range(4)]
    first = file_line(path, "<offset")
    assert [t.source.line for t in left] == [first, first + 1, first + 2, first + 3]
    assert all(t.legacy_type == "ContactSetTaskManager" for t in left)
    assert all(any("usesYarp" in w for w in t.warnings) for t in left)
    assert ts.by_name("fullPosture").legacy_type == "FullPostureTaskManager"


# --------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------


def test_cli_prints_one_line_per_task(capsys):
    files = [str(DATA / "noroot.xml"), str(DATA / "legacy.xml")]
    assert main([*files, "--robot", "none"]) == 0
    out, err = capsys.readouterr()
    # Each file on its own, after a FILE: header line.
    headers = [line for line in out.splitlines() if line.endswith(".xml:")]
    assert headers == [f"{f}:" for f in files]
    lines = [line for line in out.splitlines() if not line.endswith(".xml:")]
    ts = read(*files)
    assert len(lines) == len(ts)
    for line, spec in zip(lines, ts, strict=True):
        assert line.split()[:2] == [spec.name, spec.type]
    com = lines[0]
    assert "kp=25" in com and "kd=10(default 2√kp)" in com and "weight=2" in com
    assert "axes=XY" in com
    heel = next(line for line in lines if line.startswith("Heel "))
    assert "segment=l_sole offset=(-0.03,0.01,0)" in heel and "mu=0.7 margin=0.01" in heel
    waist = next(line for line in lines if line.startswith("Waist "))
    assert "axes=XYZ" in waist and "[legacy SegPoseTaskManager]" in waist
    # Warnings on stderr, FILE:LINE: warning:, the shared ContactSet one only once.
    legacy = DATA / "legacy.xml"
    yarp = f"{legacy}:{file_line(legacy, 'usesYarp')}: warning: task 'Stance':"
    assert err.count(yarp) == 1
    assert all(" warning: " in line for line in err.splitlines())


def test_cli_relative_and_posture_lines(capsys):
    assert main([str(DATA / "rooted.xml"), "--robot", "none"]) == 0
    out = capsys.readouterr().out
    nudge = next(line for line in out.splitlines() if line.startswith("Nudge "))
    assert "desired+=(_,0.02,_)" in nudge
    arms = next(line for line in out.splitlines() if line.startswith("Arms "))
    assert "joints=#12,#13,#14" in arms and "weights=(1,0.5,0.25)" in arms


def test_cli_error_format(capsys):
    path = DATA / "bad_number.xml"
    assert main([str(path), "--robot", "none"]) == 1
    out, err = capsys.readouterr()
    assert out == ""
    line = file_line(path, 'kp="ten"')
    assert err.strip() == f"{path}:{line}: task 'Com': <params> kp: 'ten' is not a number"
    assert "Traceback" not in err


def test_cli_missing_file(capsys, tmp_path):
    missing = tmp_path / "nope.xml"
    assert main([str(missing), "--robot", "none"]) == 1
    err = capsys.readouterr().err
    assert str(missing) in err and "No such file" in err and "Traceback" not in err


def test_cli_with_icub(capsys, icub):
    assert main([str(DATA / "noroot.xml")]) == 0
    assert len(capsys.readouterr().out.splitlines()) == 7
    path = DATA / "bad_segment.xml"
    assert main([str(path), "--robot", "icub"]) == 1
    err = capsys.readouterr().err
    line = file_line(path, "l_hnd")
    assert err.startswith(f"{path}:{line}: task 'LeftHand': unknown segment 'l_hnd'")
    assert "close matches: l_hand" in err and "valid frames" in err and "l_sole" in err


# --------------------------------------------------------------------------
# Module layout and shared value parsing
# --------------------------------------------------------------------------


def test_reader_module_keeps_the_public_names():
    import ocra_drake.taskset as package
    from ocra_drake.taskset import reader

    for name in reader.__all__:
        assert getattr(reader, name) is getattr(package, name)
    assert set(reader.__all__) == {
        "parse_taskset_string", "read_taskset", "robot_names", "validate_taskset",
    }  # fmt: skip


def test_partial_attribute_values_and_their_warnings():
    ts = parse(
        '<task name="w" type="Pose">\n'
        "  <segment>root_link</segment>\n"
        '  <offset y="0.1" qx="1"/>\n'
        '  <desired x="0.5" qz="1"/>\n'
        "</task>\n"
        '<task name="p" type="PartialPosture">\n'
        '  <joints><joint name="l_knee" des="0.2"/></joints>\n'
        "</task>",
        file="a.xml",
    )
    pose = ts.by_name("w")
    h = math.sqrt(0.5)
    np.testing.assert_array_equal(pose.offset.position, [0.0, 0.1, 0.0])  # missing → 0
    np.testing.assert_allclose(pose.offset.quaternion, [h, h, 0.0, 0.0])  # missing qw → 1
    np.testing.assert_allclose(
        pose.desired.values, [0.5, math.nan, math.nan, h, 0.0, 0.0, h]
    )  # missing position → NaN, missing qw → 1
    assert pose.warnings == (
        "a.xml:3: warning: task 'w': <offset>: quaternion (w, x, y, z) = (1, 1, 0, 0) "
        "has norm 1.41421; normalized",
        "a.xml:4: warning: task 'w': <desired>: quaternion (w, x, y, z) = (1, 0, 0, 1) "
        "has norm 1.41421; normalized",
    )
    assert ts.by_name("p").warnings == ()


@pytest.mark.parametrize(
    ("task_type", "body", "message"),
    [("Cartesian", '<segment>l_hand</segment>\n<offset x="1">0 0 0</offset>',
      "<offset> gives both text and attributes; use one of them"),
     ("CoM", '\n<desired x="1">0 0 0</desired>',
      "<desired> gives both text and attributes; use one of them"),
     ("CoM", '<params\n kp="-1"/>', "<params> kp='-1' must be ≥ 0"),
     ("PartialPosture", '<joints>\n<joint name="l_knee" weight="-0.5"/></joints>',
      "<joint> weight='-0.5' must be ≥ 0")],
)  # fmt: skip
def test_text_or_attributes_and_negative_attribute_messages(task_type, body, message):
    err = parse_error(f'<task name="a" type="{task_type}">{body}</task>')
    assert str(err) == f"errors.xml:2: task 'a': {message}"


def test_validate_taskset_messages_use_the_task_line():
    weights = TaskSpec(
        name="fp", type="FullPosture", source=SourceLocation("v.xml", 4), joint_weights=np.ones(2)
    )
    with pytest.raises(TaskSetError) as info:
        validate_taskset(TaskSet((weights,)), frames=None, joints=("a", "b", "c"))
    assert str(info.value) == (
        "v.xml:4: task 'fp': <weights> has 2 numbers; a FullPosture task needs one per "
        "robot joint (3; index: name): 0: a, 1: b, 2: c"
    )
    segment = TaskSpec(name="c", type="Cartesian", source=SourceLocation("v.xml", 7), segment="zzz")
    with pytest.raises(TaskSetError) as info:
        validate_taskset(TaskSet((segment,)), frames=("l_hand",), joints=None)
    assert str(info.value) == (
        "v.xml:7: task 'c': unknown segment 'zzz'; no close match; valid frames (1): l_hand"
    )


# --------------------------------------------------------------------------
# The validator agrees with the controller: gains at the control period,
# the controller built and ticked, the issue's bad files
# --------------------------------------------------------------------------

STANDING = Path(__file__).resolve().parents[1] / "tasksets" / "standing.xml"


def _variant(tmp_path, old: str, new: str, name: str = "bad.xml") -> tuple[Path, int]:
    """standing.xml with the first ``old`` replaced by ``new``; (path, line of the change)."""
    text = STANDING.read_text()
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1))
    return path, line_of(text, old)


def test_pd_loop_stability_bound_at_the_period():
    from ocra_drake.tasks.base import pd_gain_margin, pd_loop_radius

    T = 1e-3
    assert pd_loop_radius(60.0, 2 * math.sqrt(60.0), T) < 1.0
    assert pd_loop_radius(1e6, 2e3, T) > 1.0
    # Critically damped, the edge is kp T² ≈ 0.18; kd T < 1 whatever kp.
    edge = 0.18 / T**2
    assert pd_loop_radius(0.99 * edge, 2 * math.sqrt(0.99 * edge), T) < 1.0
    assert pd_loop_radius(1.03 * edge, 2 * math.sqrt(1.03 * edge), T) > 1.0
    assert pd_loop_radius(1.0, 0.99 / T, T) < 1.0 < pd_loop_radius(1.0, 1.01 / T, T)
    # The margin of standing.xml's CoM gains is large, kp = 1e6's is below 1.
    assert pd_gain_margin(60.0, 2 * math.sqrt(60.0), T) > 50  # kd·64 reaches kd·T = 1
    assert pd_gain_margin(1e6, 2e3, T) < 1.0
    # Slower control, smaller stable gains.
    assert (
        pd_loop_radius(1e5, 2 * math.sqrt(1e5), 1e-3)
        < 1.0
        < pd_loop_radius(1e5, 2 * math.sqrt(1e5), 4e-3)
    )


@pytest.mark.parametrize(
    ("old", "new", "fragments"),
    [
        ('<params kp="60" weight="1.0"', '<params weight="1.0"', ["kp is required"]),
        ('mu="1.0"', 'mu="0"', ["mu='0' must be > 0"]),
        ('margin="0.05"', 'margin="1e6"', ["margin=1000000.0", "<= 1000 (N)"]),
        ('kp="60" weight="1.0"', 'kp="60" weight="1e160"', ["weight='1e160'", "[0, 1e+06]"]),
        ('kp="60"', 'kp="６０"', ["'６０' is not a number"]),
        (
            'kp="60"',
            'kp="1e6"',
            ["kp=1e+06, kd=2000", "unstable at the control period 0.001 s", "kp < 1.8e+05"],
        ),
    ],
)
def test_the_issues_bad_files_are_refused_with_file_and_line(tmp_path, capsys, old, new, fragments):
    path, line = _variant(tmp_path, old, new)
    assert main([str(path)]) == 1
    out, err = capsys.readouterr()
    assert out == "" and "Traceback" not in err
    assert err.startswith(f"{path}:"), err
    # The line of the offending element (the <task> line for a missing kp).
    reported = int(err.split(":")[1])
    assert reported in (line, line - 1), (reported, line)
    for fragment in fragments:
        assert fragment in err, err


def test_a_quaternion_far_from_unit_norm_is_refused(tmp_path, capsys):
    """A component of 1e308 (a typo or an overflow) would, normalized, turn a sole's
    contact frame into another one: refused with its line; OCRA's (1, 0, 0, 1) style
    (norm within [0.5, 2]) is normalized with a warning.

    Broken by: normalizing any finite quaternion."""
    path, line = _variant(tmp_path, 'qx="0.707107"', 'qx="1e308"')
    assert main(["--robot", "none", str(path)]) == 1
    err = capsys.readouterr().err
    assert f"{path}:{line}:" in err and "far from 1" in err
    from ocra_drake.tasks.pose import PoseTaskConfig

    with pytest.raises(ConfigError, match="far from 1"):
        PoseTaskConfig(name="p", kp=1.0, frame="l_hand", quaternion_FB=(0.0, 0.0, 0.0, 1e3))


def test_gains_near_the_edge_warn_and_the_rate_matters(tmp_path, capsys):
    # kp = 1e5 (kd = 2√kp): stable at 1 kHz, but within a factor 2 of the edge.
    path, line = _variant(tmp_path, 'kp="60"', 'kp="1e5"')
    assert main([str(path)]) == 0
    err = capsys.readouterr().err
    assert f"{path}:{line}: warning: task 'ComTask': kp=100000" in err
    assert "close to the stability edge" in err
    # At 250 Hz the same gains are unstable.
    assert main([str(path), "--rate", "250"]) == 1
    assert "unstable at the control period 0.004 s" in capsys.readouterr().err
    assert main([str(STANDING), "--rate", "0"]) == 2


def test_the_controller_warns_about_gains_the_validator_refuses(tmp_path):
    from ocra_drake.robots.icub import make_icub_control_plant
    from ocra_drake.server import WholeBodyController
    from ocra_drake.tasks.base import GainStabilityWarning

    path, line = _variant(tmp_path, 'kp="60"', 'kp="1e6"')
    with pytest.warns(GainStabilityWarning, match=rf"{re.escape(str(path))}:{line}:.*unstable"):
        WholeBodyController(plant=make_icub_control_plant(), taskset=read_taskset(path))


def test_the_validator_builds_the_controller(tmp_path, capsys):
    # Only contacts: the reader accepts it, building the controller does not.
    text = STANDING.read_text()
    start, stop = text.index('  <task name="FullPosture"'), text.index("  <!-- Left sole")
    path = tmp_path / "contacts_only.xml"
    path.write_text(text[:start] + text[stop:])
    assert main([str(path), "--robot", "none"]) == 0
    capsys.readouterr()
    assert main([str(path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"{path}:") and "no task to optimize" in err
    assert "Traceback" not in err
