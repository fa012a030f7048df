"""The models and task sets are package data: read through importlib.resources, carried by the
wheel's file lists, and a shipped task set is found by name from any folder."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from ocra_drake.data import models_dir, tasksets_dir
from ocra_drake.exceptions import ModelError
from ocra_drake.robots.arm import ARM_URDF
from ocra_drake.robots.icub import ICUB_MODEL_DIR, ICUB_URDF
from ocra_drake.taskset import (
    TASKSETS_DIR,
    read_taskset,
    resolve_taskset_path,
    shipped_taskset_names,
)

REPO = Path(__file__).resolve().parents[1]


def data_packages() -> dict[str, tuple[str, list[str]]]:
    """setup.py's DATA_PACKAGES (read, not run): package → (folder, file patterns)."""
    tree = ast.parse((REPO / "setup.py").read_text())
    values = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name):
            name = node.targets[0].id
            if name in ("MODEL_FILES", "DATA_PACKAGES"):
                values[name] = node.value
    model_files = ast.literal_eval(values["MODEL_FILES"])
    packages = {}
    for key, value in zip(
        values["DATA_PACKAGES"].keys, values["DATA_PACKAGES"].values, strict=True
    ):
        folder, files = value.elts
        patterns = model_files if isinstance(files, ast.Name) else ast.literal_eval(files)
        packages[ast.literal_eval(key)] = (ast.literal_eval(folder), patterns)
    return packages


def test_the_data_is_read_from_the_packages_of_the_repository_folders():
    assert models_dir() == REPO / "models"  # the editable install maps the repository's own
    assert tasksets_dir() == TASKSETS_DIR == REPO / "tasksets"
    assert models_dir() / "icub" == ICUB_MODEL_DIR and ICUB_URDF.is_file()
    assert ARM_URDF.parent == models_dir() / "arm" and ARM_URDF.is_file()
    assert "standing.xml" in shipped_taskset_names()


def test_the_wheel_carries_every_file_the_models_and_task_sets_read():
    """Every file the URDFs name (meshes), their package.xml and every task set match a
    pattern of setup.py's package data, so a non-editable install has them."""
    packages = data_packages()
    folder, patterns = packages["ocra_drake.data.models"]
    root = REPO / folder
    needed = []
    for urdf in root.glob("*/*.urdf"):
        needed += [urdf, urdf.parent / "package.xml"]
        for uri in re.findall(r'filename="package://[^/]+/([^"]+)"', urdf.read_text()):
            needed.append(urdf.parent / uri)
    assert len(needed) > 40  # both robots and iCub's meshes
    for path in needed:
        relative = path.relative_to(root)
        assert path.is_file(), path
        assert any(relative.match(p) for p in patterns), f"{relative} is not package data"
    folder, patterns = packages["ocra_drake.data.tasksets"]
    for path in (REPO / folder).glob("*.xml"):
        assert any(path.relative_to(REPO / folder).match(p) for p in patterns), path


def test_a_shipped_task_set_is_found_by_name_from_another_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for written in ("tasksets/standing.xml", "standing.xml"):
        assert resolve_taskset_path(written) == TASKSETS_DIR / "standing.xml"
    assert read_taskset("tasksets/standing.xml").files == (str(TASKSETS_DIR / "standing.xml"),)
    # A file that exists is read as it is, even with a shipped name.
    (tmp_path / "tasksets").mkdir()
    own = tmp_path / "tasksets" / "standing.xml"
    own.write_text("<taskSet/>")
    assert resolve_taskset_path("tasksets/standing.xml") == Path("tasksets/standing.xml")


@pytest.mark.parametrize("written", ["other/standing.xml", "missing.xml", "/no/standing.xml"])
def test_a_missing_task_set_names_the_folder_and_the_shipped_ones(tmp_path, monkeypatch, written):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(FileNotFoundError) as info:
        resolve_taskset_path(written)
    error = info.value
    assert error.filename == written and error.strerror.startswith("No such file")
    assert "standing.xml, standing_balance.xml, standing_com_outside.xml" in error.strerror
    assert (str(tmp_path) in error.strerror) == (not written.startswith("/"))


def test_a_source_checkout_without_an_install_is_told_to_install(monkeypatch):
    """PYTHONPATH=checkout (no pip install): the data packages are not importable."""
    import importlib.resources

    from ocra_drake import data

    def not_installed(package):
        raise ModuleNotFoundError(package)

    monkeypatch.setattr(importlib.resources, "files", not_installed)
    with pytest.raises(ModelError, match=r"is not installed.*pip install -e \."):
        data.models_dir()
