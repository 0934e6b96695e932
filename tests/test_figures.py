"""``laneless figures``: non-empty PNGs whose pixels follow the data."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENARIOS, run_cli, run_scenario

pytest.importorskip("matplotlib")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("figures")
    a = run_scenario(SCENARIOS / "paper_steady.yaml", d / "a", "--duration", "300", "--no-theory")
    b = run_scenario(SCENARIOS / "paper_steady.yaml", d / "b", "--duration", "300", "--no-theory", "--seed", "3")
    return a, b


def _pixels(path) -> np.ndarray:
    import matplotlib.image as mpimg

    return np.asarray(mpimg.imread(path), dtype=float)


def test_figures_writes_every_png(runs, tmp_path):
    a, b = runs
    proc = run_cli("figures", str(a.rrd_path), "--out", str(tmp_path), "--at-s", "0", "--at-s", "300",
                   "--reference", str(b.rrd_path), "--cars", "10,11,12")
    assert proc.returncode == 0, proc.stderr
    for name in ("formation", "x_vs_time", "vy_vs_time", "spacing_errors"):
        p = tmp_path / f"{name}.png"
        assert p.is_file() and p.stat().st_size > 10_000, name
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        px = _pixels(p)
        assert px.std() > 0.05, name  # not a blank page


def test_formation_snapshots_change_with_the_formation(runs, tmp_path):
    """Two snapshots of the moving formation differ, and the same one drawn twice does not."""
    from sandbox.io.figures import formation_snapshots
    from sandbox.io.readback import read_recording

    rec = read_recording(runs[0].rrd_path)
    early = formation_snapshots(rec, tmp_path / "early.png", [0.0])
    late = formation_snapshots(rec, tmp_path / "late.png", [300.0])
    again = formation_snapshots(rec, tmp_path / "again.png", [0.0])
    e, late_px, g = _pixels(early), _pixels(late), _pixels(again)
    assert e.shape == late_px.shape
    assert np.array_equal(e, g)
    changed = np.mean(np.any(np.abs(e - late_px) > 0.1, axis=-1))
    assert changed > 0.005, changed


def test_time_plots_follow_the_data(runs, tmp_path):
    from sandbox.io.figures import errors_against_time, x_against_time
    from sandbox.io.readback import read_recording

    ra, rb = (read_recording(r.rrd_path) for r in runs)
    xa = _pixels(x_against_time(ra, tmp_path / "xa.png"))
    xb = _pixels(x_against_time(rb, tmp_path / "xb.png"))
    assert np.mean(np.any(np.abs(xa - xb) > 0.1, axis=-1)) > 0.002
    ea = _pixels(errors_against_time(ra, tmp_path / "ea.png"))
    eb = _pixels(errors_against_time(rb, tmp_path / "eb.png"))
    assert not np.array_equal(ea, eb)


def test_figures_rejects_unknown_cars(runs, tmp_path):
    proc = run_cli("figures", str(runs[0].rrd_path), "--out", str(tmp_path), "--cars", "999")
    assert proc.returncode == 2 and "999" in proc.stderr and "Traceback" not in proc.stderr
