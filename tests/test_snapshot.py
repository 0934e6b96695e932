"""``laneless snapshot``: a picture from the real rerun viewer, headless.

Needs a Vulkan driver (Debian: mesa-vulkan-drivers libvulkan1, which .ci/run installs); the tests
skip, saying so, only when none is installed.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENARIOS, run_cli, run_scenario

from sandbox.io.viewer import rerun_executable, vulkan_available

_ok, _why = vulkan_available()
pytestmark = [
    pytest.mark.skipif(not _ok, reason=f"no Vulkan driver for the headless rerun viewer: {_why}"),
    pytest.mark.skipif(rerun_executable() is None, reason="the rerun viewer binary is missing"),
]


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    return run_scenario(SCENARIOS / "paper_steady.yaml", tmp_path_factory.mktemp("snapshot"),
                        "--duration", "300", "--no-theory").rrd_path


def _pixels(path) -> np.ndarray:
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(path.read_bytes())).convert("RGB"), dtype=np.int16)


def test_snapshot_is_a_real_picture_of_the_road(recording, tmp_path):
    early, late = tmp_path / "early.png", tmp_path / "late.png"
    for t, out in ((0.0, early), (300.0, late)):
        proc = run_cli("snapshot", str(recording), "--at-s", str(t), "--png", str(out), "--view", "Road",
                       timeout_s=120)
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    a, b = _pixels(early), _pixels(late)
    assert a.shape[0] > 200 and a.shape[1] > 200
    # Not blank: many colours (cars by level, arrows, walls) on the dark background.
    colours = np.unique(a.reshape(-1, 3), axis=0).shape[0]
    assert colours > 50, colours
    bright = np.mean(a.max(axis=-1) > 80)
    assert 0.002 < bright < 0.9, bright
    # The formation moved between the two times, so the pictures differ.
    assert a.shape == b.shape
    assert np.mean(np.any(np.abs(a - b) > 40, axis=-1)) > 0.002


def test_snapshot_of_the_whole_viewer(recording, tmp_path):
    out = tmp_path / "all.png"
    proc = run_cli("snapshot", str(recording), "--png", str(out), "--max-size", "1280", timeout_s=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    px = _pixels(out)
    assert max(px.shape[:2]) == 1280
    assert np.unique(px.reshape(-1, 3), axis=0).shape[0] > 50
