"""Fuzzing the task-set validator with mutations of the shipped task sets.

Each mutation changes one thing in one of ``tasksets/*.xml`` (an attribute's
value, a number written in an odd form, an element's text, an element
removed or duplicated, an attribute removed). For every mutated file the
validator (:func:`ocra_drake.taskset.__main__.check_files`, what
``python -m ocra_drake.taskset --robot icub`` runs) must either accept it or
refuse it with a :class:`~ocra_drake.exceptions.TaskSetError` (no other
exception, no hang), and every file it accepts must build a controller here
that ticks once at rest with finite torques.

The count is seeded and bounded for CI (150); set ``OCRA_FUZZ_COUNT`` (and
``OCRA_FUZZ_SEED``) for a longer run locally.
"""

from __future__ import annotations

import copy
import os
import random
import signal
import warnings

import numpy as np
import pytest
from lxml import etree
from utils import TASKSETS

from ocra_drake.exceptions import TaskSetError
from ocra_drake.taskset.__main__ import check_files, main

COUNT = int(os.environ.get("OCRA_FUZZ_COUNT", "150"))
SEED = int(os.environ.get("OCRA_FUZZ_SEED", "20261216"))
#: Seconds one mutation may take (validation, build and tick) before it counts as a hang.
TIME_LIMIT = 30

ODD_VALUES = [
    "0", "-0", "-1", "1e6", "1e160", "1e308", "-1e308", "1e999", "1e-320", "nan", "NaN",
    "inf", "-inf", "", " ", "abc", "６０", "٣", "0x10", "1_000", "1,5", "+5", ".5", "5.",
    "1e", "--1", "true", "false", "X", "XYZR", "xyz", "3 4", "\t7\n", "1e6 1e6", "-1e-9",
    "2147483648", "99999999999999999999", "0.0001", "1000", "l_sole", "r_hand", "none",
]  # fmt: skip


def _odd_form(value: str, rng: random.Random) -> str:
    """The same number written another way (exponent, sign, padding, Unicode digits)."""
    try:
        x = float(value)
    except ValueError:
        return rng.choice(ODD_VALUES)
    forms = [
        f"{x:e}",
        f"{x:+}",
        f"  {value}  ",
        f"{value}e0",
        f"0{value}",
        f"{x:.30f}",
        value.replace("0", "０"),
        value.replace(".", ","),
        f"{x * 1e300:g}",
        f"{-x:g}",
        f"{x:g}\u00a0",
    ]
    return rng.choice(forms)


def mutate(root, rng: random.Random) -> str:
    """Applies one random mutation to the tree ``root`` in place; returns what it did."""
    elements = [e for e in root.iter() if isinstance(e.tag, str)]
    inner = [e for e in elements if e.getparent() is not None]
    with_attrs = [e for e in elements if e.attrib]
    with_text = [e for e in elements if (e.text or "").strip()]
    kind = rng.choice(["value", "value", "odd", "text", "remove", "duplicate", "drop-attr"])
    if kind in ("value", "odd", "drop-attr") and with_attrs:
        element = rng.choice(with_attrs)
        key = rng.choice(sorted(element.attrib))
        if kind == "drop-attr":
            del element.attrib[key]
            return f"removed {key!r} of <{element.tag}> line {element.sourceline}"
        value = rng.choice(ODD_VALUES) if kind == "value" else _odd_form(element.get(key), rng)
        element.set(key, value)
        return f"<{element.tag}> line {element.sourceline}: {key}={value!r}"
    if kind == "text" and with_text:
        element = rng.choice(with_text)
        words = element.text.split()
        i = rng.randrange(len(words))
        words[i] = _odd_form(words[i], rng) if rng.random() < 0.5 else rng.choice(ODD_VALUES)
        element.text = " ".join(words)
        return f"<{element.tag}> line {element.sourceline}: text {element.text!r}"
    if kind == "duplicate" and inner:
        element = rng.choice(inner)
        element.addnext(copy.deepcopy(element))
        return f"duplicated <{element.tag}> line {element.sourceline}"
    if inner:
        element = rng.choice(inner)
        element.getparent().remove(element)
        return f"removed <{element.tag}> line {element.sourceline}"
    return "nothing"


def _tick_once(taskset, plant):
    """Builds the controller of an accepted task set and ticks it once at rest."""
    from pydrake.systems.analysis import Simulator

    from ocra_drake.robots.icub import icub_standing_positions
    from ocra_drake.server import WholeBodyController

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        controller = WholeBodyController(plant=plant, taskset=taskset)
    context = controller.CreateDefaultContext()
    x0 = np.concatenate([icub_standing_positions(plant), np.zeros(plant.num_velocities())])
    controller.GetInputPort("estimated_state").FixValue(context, x0)
    Simulator(controller, context).AdvanceTo(5e-4)
    status = controller.GetOutputPort("status").Eval(context)
    torques = controller.GetOutputPort("actuation").Eval(context)
    assert status.ticks == 1
    assert np.all(np.isfinite(torques))


class _HangError(Exception):
    pass


def _alarm(signum, frame):
    raise _HangError()


def test_mutated_tasksets_are_refused_cleanly_or_build_a_working_controller(tmp_path, icub_plant):
    rng = random.Random(SEED)
    # The shipped task sets for iCub (those the validator accepts as they are).
    sources = []
    for path in sorted(TASKSETS.glob("*.xml")):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                check_files([path], plant=icub_plant)
        except TaskSetError:
            continue
        sources.append(path)
    assert len(sources) >= 5, sources
    originals = {p: p.read_bytes() for p in sources}
    accepted = refused = 0
    previous = signal.signal(signal.SIGALRM, _alarm)
    try:
        for i in range(COUNT):
            source = rng.choice(sources)
            root = etree.fromstring(originals[source])
            what = mutate(root, rng)
            path = tmp_path / f"m{i}_{source.name}"
            path.write_bytes(etree.tostring(root, xml_declaration=True, encoding="utf-8"))
            signal.alarm(TIME_LIMIT)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    taskset, _ = check_files([path], plant=icub_plant)
            except TaskSetError as e:
                refused += 1
                assert str(path) in str(e), f"mutation {i} ({source.name}: {what}): {e}"
                continue
            except _HangError:
                pytest.fail(f"mutation {i} ({source.name}: {what}) hung > {TIME_LIMIT} s")
            except Exception as e:  # anything else is the bug this test hunts
                pytest.fail(
                    f"mutation {i} ({source.name}: {what}) raised {type(e).__name__}: {e}\n"
                    + path.read_text(errors="replace")
                )
            finally:
                signal.alarm(0)
            accepted += 1
            signal.alarm(TIME_LIMIT)
            try:
                _tick_once(taskset, icub_plant)
            except _HangError:
                pytest.fail(f"mutation {i} ({source.name}: {what}): the tick hung")
            except Exception as e:
                pytest.fail(
                    f"mutation {i} ({source.name}: {what}) was accepted but its controller "
                    f"does not tick: {type(e).__name__}: {e}"
                )
            finally:
                signal.alarm(0)
    finally:
        signal.signal(signal.SIGALRM, previous)
    print(f"{COUNT} mutations: {accepted} accepted (built and ticked), {refused} refused")
    # The mutations must exercise both outcomes.
    assert accepted > COUNT // 10 and refused > COUNT // 10, (accepted, refused)


def test_the_validator_cli_never_shows_a_traceback(tmp_path, capsys):
    rng = random.Random(SEED + 1)
    source = TASKSETS / "standing.xml"
    for i in range(5):
        root = etree.fromstring(source.read_bytes())
        mutate(root, rng)
        path = tmp_path / f"cli{i}.xml"
        path.write_bytes(etree.tostring(root))
        assert main([str(path)]) in (0, 1)
        assert "Traceback" not in capsys.readouterr().err
