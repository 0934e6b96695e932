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
    pytest.mark.system,
    pytest.mark.slow,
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
                       timeout_s=120, process=True)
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


def test_snapshot_of_the_whole_viewer(recording, tmp_path, monkeypatch):
    out, scratch = tmp_path / "all.png", tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setenv("TMPDIR", str(scratch))  # the viewer's own folders there: none may be left behind
    proc = run_cli("snapshot", str(recording), "--png", str(out), "--max-size", "1280", timeout_s=120, process=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert not any(scratch.iterdir()), sorted(p.name for p in scratch.iterdir())
    px = _pixels(out)
    assert max(px.shape[:2]) == 1280
    assert np.unique(px.reshape(-1, 3), axis=0).shape[0] > 50


def _listening(pid: int) -> set[tuple[str, int]]:
    """(address, port) of every TCP socket in LISTEN state held by ``pid`` or its descendants."""
    import psutil

    found = set()
    try:
        procs = [psutil.Process(pid), *psutil.Process(pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        return found
    for p in procs:
        try:
            conns = p.net_connections(kind="tcp") if hasattr(p, "net_connections") else p.connections(kind="tcp")
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
        found |= {(c.laddr.ip, c.laddr.port) for c in conns if c.status == psutil.CONN_LISTEN}
    return found


def test_snapshot_is_quiet_and_listens_on_loopback_only(recording, tmp_path):
    """While `laneless snapshot` runs, every listening socket of it and its viewer is on 127.0.0.1;
    stderr stays empty (no rerun logs, colours or XDG_RUNTIME_DIR complaints)."""
    import subprocess
    import sys
    import time

    from conftest import ROOT

    out = tmp_path / "quiet.png"
    proc = subprocess.Popen([sys.executable, "-m", "sandbox", "snapshot", str(recording), "--png", str(out),
                             "--max-size", "960"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen: set[tuple[str, int]] = set()
    while proc.poll() is None:
        seen |= _listening(proc.pid)
        time.sleep(0.2)
    stdout, stderr = proc.communicate()
    assert proc.returncode == 0, stderr[-2000:]
    assert seen, "no listening socket was seen while the viewer ran"
    assert {ip for ip, _ in seen} == {"127.0.0.1"}, seen
    assert stderr == "", stderr[-2000:]
    # The top panel (where the viewer puts its "Software rasterizer" / "Docker" notices) is hidden:
    # no orange notice text in the top strip.
    px = _pixels(out)
    top = px[: px.shape[0] // 30]
    orange = (top[..., 0] > 180) & (top[..., 1] > 80) & (top[..., 1] < 190) & (top[..., 2] < 90)
    assert orange.sum() < 5, int(orange.sum())


def test_snapshot_of_a_file_that_is_not_a_recording_fails_at_once(tmp_path):
    bad = tmp_path / "notes.rrd"
    bad.write_text("not a recording\n")
    # "At once": refused before a viewer starts. The timeout is a hang guard only (~2 s quiet), no deadline.
    proc = run_cli("snapshot", str(bad), "--png", str(tmp_path / "x.png"), timeout_s=120, process=True)
    assert proc.returncode == 2
    assert "notes.rrd" in proc.stderr and "not a rerun recording" in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
