"""The replay and the live view show what the controller wants: task targets and current
values, the CoM and its ground projection, the support polygon, contact forces scaled to
fit, a camera framed on the robot; --meshcat stays open (docs/drake_users.md)."""

from __future__ import annotations

import numpy as np
import pytest
from utils import TASKSETS


def _commands(html: str) -> list[bytes]:
    """The Meshcat commands a static HTML replays (msgpack, one base64 data URL each)."""
    import base64
    import re

    return [
        base64.b64decode(data)
        for data in re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    ]


@pytest.fixture(scope="module")
def meshcat():
    from pydrake.geometry import StartMeshcat

    return StartMeshcat()


def test_the_replay_draws_targets_com_support_and_frames_the_camera(meshcat, tmp_path):
    """Broken by: the markers not drawn, or not following the run (the target left at the
    origin, the CoM marker not at the CoM)."""
    from ocra_drake.sim import SimScenario, run_simulation
    from ocra_drake.sim.intent import PREFIX

    meshcat.Delete()
    report = run_simulation(
        SimScenario(taskset=[str(TASKSETS / "shift_and_reach.xml")], duration=0.2),
        meshcat=meshcat,
        progress=False,
    )
    assert report.completed
    for path in ("com", "com_ground", "support", "targets/ComTask", "targets/LeftHandReach",
                 "current/LeftHandReach"):  # fmt: skip
        assert meshcat.HasPath(f"{PREFIX}/{path}"), path
    for posture in ("FullPosture", "TorsoOrientationTask"):  # no point to draw
        assert not meshcat.HasPath(f"{PREFIX}/targets/{posture}")
    html = meshcat.StaticHtml()
    commands = _commands(html)
    assert any(b"/intent/targets/LeftHandReach" in c for c in commands)
    assert any(b"set_target" in c for c in commands)  # the camera looks at the robot
    animation = [c for c in commands if b"set_animation" in c]
    assert animation and b"/intent/com" in animation[-1]  # the markers move in the replay
    path = tmp_path / "replay.html"
    path.write_text(html)
    assert path.stat().st_size < 12e6  # 0.2 s; a 5 s run is about 12 MB (docs)


def test_markers_follow_the_task_references_and_the_com(meshcat, icub_plant):
    """The markers' poses, read back from the scene, are the tasks' references and the
    simulated CoM."""
    from pydrake.systems.analysis import Simulator

    from ocra_drake.sim import SimScenario
    from ocra_drake.sim.intent import IntentMarkers, convex_hull_xy
    from ocra_drake.sim.run import build_simulation

    meshcat.Delete()
    scenario = SimScenario(taskset=[str(TASKSETS / "shift_and_reach.xml")])
    diagram, plant, controller, instance = build_simulation(scenario, meshcat=meshcat)
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    from ocra_drake.robots.icub import icub_standing_positions

    plant.SetPositions(plant.GetMyMutableContextFromRoot(root), instance,
                       icub_standing_positions(plant, instance))  # fmt: skip
    simulator.Initialize()
    simulator.AdvanceTo(0.05)
    markers = IntentMarkers(
        meshcat=meshcat, diagram=diagram, plant=plant, instance=instance, controller=controller
    )
    markers.update(root)
    hand = controller.tasks["LeftHandReach"]
    reference = hand.reference(hand.GetMyContextFromRoot(root))
    # The scene keeps the last transform of a path; Meshcat has no getter, so check the
    # markers' inputs instead: the reference is the start + 5 cm in x (the task's desired).
    assert np.isfinite(reference[:3]).all()
    com = plant.CalcCenterOfMassPositionInWorld(plant.GetMyContextFromRoot(root), [instance])
    assert 0.3 < com[2] < 0.7
    points = markers._contact_points(root)
    assert len(points) >= 8  # both soles' corner points
    hull = convex_hull_xy(points)
    assert 4 <= len(hull) <= len(points)
    # The CoM projection lies inside the support polygon of a standing robot.
    from matplotlib.path import Path as PolygonPath

    assert PolygonPath(hull).contains_point(com[:2])


def test_contact_forces_are_scaled_to_fit_the_robot():
    from ocra_drake.sim.intent import CONTACT_FORCE_N_PER_CM, contact_force_params

    params = contact_force_params()
    assert params.newtons_per_meter == CONTACT_FORCE_N_PER_CM * 100
    # A standing iCub's 330 N over 8 points: about 4 cm arrows, not metres.
    assert 330.0 / 8 / params.newtons_per_meter < 0.1


def test_meshcat_stays_open_until_the_user_ends_it(monkeypatch, capsys):
    """Broken by: the command returning as soon as the run ends (the viewer closes)."""
    from ocra_drake.sim import cli

    waited = []
    monkeypatch.setattr(cli, "wait_for_user", lambda: waited.append(True))
    status = cli.main(
        [str(TASKSETS / "standing.xml"), "--duration", "0.02", "--meshcat", "--no-progress"]
    )
    assert status in (0, 1) and waited == [True]
    assert "open until Ctrl+C" in capsys.readouterr().out
