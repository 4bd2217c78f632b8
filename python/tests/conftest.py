"""Shared fixtures: a tiny synthetic sequence as a FoundationPose / YCBInEOAT folder."""
import importlib.util
import os
import subprocess

import pytest

SOURCE = os.environ.get("GRCPOSE_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
WORK = os.environ.get("GRCPOSE_PYTHON_WORK", "/tmp/grcpose-pytest")
BIN = os.environ.get("GRCPOSE_BIN", os.path.join(SOURCE, "build", "src", "grcpose", "app", "grcpose"))


def _make_ycb():
    spec = importlib.util.spec_from_file_location(
        "make_ycb_folder", os.path.join(SOURCE, "tests", "app", "make_ycb_folder.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.make


@pytest.fixture(scope="session")
def sequence():
    """(folder, mesh, mesh_to_model json): 6 frames, 320x240, first frame's mask only."""
    os.makedirs(WORK, exist_ok=True)
    ds = os.path.join(WORK, "ds")
    if not os.path.isdir(os.path.join(ds, "test")):
        subprocess.run([BIN, "synth", "--out", ds, "--seed", "4", "--scenes", "1", "--frames", "6",
                        "--width", "320", "--height", "240"], check=True, capture_output=True)
    folder = os.path.join(WORK, "seq")
    _make_ycb()(ds, folder, first_mask_only=True)
    return (folder, os.path.join(ds, "generated", "obj_000001.ply"),
            os.path.join(ds, "generated", "obj_000001_to_model.json"))


@pytest.fixture(scope="session")
def model(sequence):
    import grcpose
    folder, mesh, to_model = sequence
    return grcpose.ObjectModel.from_mesh(mesh, metric=False, model_from_mesh=to_model)
