"""Issue 22 item 1 (read-back) and 5 (inspect), issue 23 item 6: the long-format read of a recording (one row
per recorded car-frame), ``laneless inspect`` of an open road, and the space-time diagram.

The truth the reads are checked against is the recorder's own input: every frame's ids and positions as the
run handed them to :meth:`sandbox.io.recording.RerunRecorder.frame`, counted on the way in."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sandbox.cli import main

ROOT = Path(__file__).resolve().parents[2]

#: The shipped open_road (Poisson 2,700 veh/h in three slots, exit at 600 m) for 60 s, a frame a second.
OPEN_ROAD = """\
name: open_long
seed: 3
time: {dt_s: 0.05, substeps: 1, duration_s: 60, record_every: 20}
road: {width_m: 16, length_m: 300}
leader: {speed_mps: 15.0}
sensing:
  y: {cone_deg: 120, range_m: 30}
  x: {cone_deg: 180, range_m: 6}
  level_tol_m: 3.0
laws:
  W: 1.0
  y: {b: 1.2, k: 0.36, g_m: 20}
  x: {b: 1.2, k: 0.36, g_m: 4}
demand:
  - {rate_veh_per_h: 2700, headway: poisson, speed_mps: 15, x_m: [4, 8, 12]}
detectors:
  - {name: loop_200, kind: loop, y_m: 200, interval_s: 30}
  - {name: mid, kind: section, from_y_m: 100, to_y_m: 250, interval_s: 30}
"""


class _Run:
    def __init__(self, rrd: Path, summary: dict, frames: list):
        self.rrd, self.summary, self.frames = rrd, summary, frames
        """frames: (tick, t_s, ids, y_m, vy_mps) as handed to the recorder, in order."""


def _class_of(car_id) -> str:
    """The class the open-road fixture hands the recorder for each car (a stand-in for a run's class mix)."""
    return "bus" if int(car_id) % 3 == 0 else "car"


def _recorded_run(tmp: Path, args: list[str], classes: bool = False) -> _Run:
    """``laneless run`` in this process, with the recorder's input counted frame by frame (``classes``: each
    frame also carries per-car class names, as ``Frame.classes``), sent every 16 frames: a long run's many sends
    in a run that takes well under the recorder's one second between sends (a file cut short then ends
    mid-run, as a killed long run's does)."""
    from sandbox.io.recording import RerunRecorder

    seen: list = []
    original = RerunRecorder.frame
    original_init = RerunRecorder.__init__

    def sending_often(self, *a, **k):
        k.setdefault("buffer_frames", 16)
        original_init(self, *a, **k)

    def counting(self, f):
        seen.append((int(f.tick), float(f.t_s), np.array(f.ids, dtype=np.int64), np.array(f.state.y, dtype=float),
                     np.array(f.state.vy, dtype=float)))
        if classes:
            f = f._replace(classes=tuple(_class_of(i) for i in f.ids))
        return original(self, f)

    rrd, summ = tmp / "run.rrd", tmp / "summary.json"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(RerunRecorder, "frame", counting)
        mp.setattr(RerunRecorder, "__init__", sending_often)
        assert main(["run", *args, "--out", str(rrd), "--summary", str(summ), "--no-theory"]) == 0
    return _Run(rrd, json.loads(summ.read_text()), seen)


@pytest.fixture(scope="module")
def open_run(tmp_path_factory) -> _Run:
    d = tmp_path_factory.mktemp("open_long")
    (d / "open.yaml").write_text(OPEN_ROAD)
    return _recorded_run(d, [str(d / "open.yaml")], classes=True)


@pytest.fixture(scope="module")
def closed_run(tmp_path_factory) -> _Run:
    return _recorded_run(tmp_path_factory.mktemp("closed_long"),
                         [str(ROOT / "scenarios" / "paper_steady.yaml"), "--duration", "30"])


def test_the_long_read_has_exactly_the_car_frames_recorded(open_run, capsys):
    """One row per car the recorder was given at each frame, no more (no frames x ids), none missing, no NaN;
    the cars that passed are every car that entered (the summary), each id one unbroken life."""
    from sandbox.io.readback import read_car_frames, read_recording

    capsys.readouterr()
    cf = read_car_frames(open_run.rrd)
    frames = open_run.frames
    assert len(cf) == sum(f[2].size for f in frames) and cf.n_frames == len(frames)
    truth = {(t, int(i)): (y, v) for t, _, ids, ys, vs in frames for i, y, v in zip(ids, ys, vs)}
    got = {(int(t), int(i)): (y, v) for t, i, y, v in zip(cf.tick, cf.id, cf.y_m, cf.vy_mps)}
    assert got == truth  # the same (tick, id) pairs with the same float64 values
    for name, col in cf.columns().items():
        if getattr(col, "dtype", None) is not None and col.dtype.kind == "f":
            assert np.isfinite(col).all(), name
    fleet = open_run.summary["fleet"]
    assert fleet["left"] > 5 and fleet["on_road_at_end"] > 5  # cars came and went during the minute
    assert cf.ids.size == fleet["entered"]  # a car is on the 300 m road for 20 s: every one was recorded
    for cid, rows in cf.cars():  # ids never reused: each id's frames are one run, entered once and gone for good
        fr = cf.frame[rows]
        assert np.all(np.diff(fr) == 1), cid
    # frame-major, ascending ids within a frame (the export's order), and the offsets delimit the frames
    key = cf.frame * (int(cf.id.max()) + 1) + cf.id
    assert np.all(np.diff(key) > 0)
    assert [cf.id[cf.rows_of_frame(k)].tolist() for k in range(cf.n_frames)] == [sorted(f[2].tolist()) for f in frames]
    # Recording.car_frames is the same table, and the wide matrices are not built until asked for
    rec = read_recording(open_run.rrd)
    assert rec.fleet_changes and not rec.wide_built
    assert len(rec.car_frames) == len(cf) and np.array_equal(rec.car_frames.y_m, cf.y_m)
    assert rec.y_m.shape == (cf.n_frames, cf.ids.size) and rec.wide_built and rec.fleet_changes
    df = cf.to_pandas()
    assert len(df) == len(cf) and list(df.columns[:3]) == ["t_s", "tick", "id"] and df["y_m"].notna().all()


def test_the_long_read_matches_the_wide_read(open_run, closed_run):
    """Closed platoon: the long read (from the file's rows) equals the wide matrices (the closed reader), cell
    by cell. Open road: the wide matrices built from it equal frames x ids filled from the recorder's input,
    NaN outside each car's life."""
    from sandbox.io.readback import read_car_frames, read_recording

    rec = read_recording(closed_run.rrd)
    cf = read_car_frames(closed_run.rrd)
    assert not rec.fleet_changes and len(cf) == rec.n_frames * rec.n_cars
    for long_name, wide in (("x_m", rec.x_m), ("y_m", rec.y_m), ("vx_mps", rec.vx_mps), ("vy_mps", rec.vy_mps),
                            ("level", rec.levels)):
        assert np.array_equal(getattr(cf, long_name), wide.reshape(-1)), long_name
    assert np.array_equal(cf.targets["x_f"], rec.x_f.reshape(-1))
    assert np.array_equal(cf.id, np.tile(rec.ids, rec.n_frames))

    rec = read_recording(open_run.rrd)
    ids = np.unique(np.concatenate([f[2] for f in open_run.frames]))
    want = np.full((len(open_run.frames), ids.size), np.nan)
    for k, (_, _, fid, y, _) in enumerate(open_run.frames):
        want[k, np.searchsorted(ids, fid)] = y
    assert np.array_equal(rec.ids, ids)
    assert np.array_equal(rec.y_m, want, equal_nan=True)


def test_export_writes_one_row_per_car_frame_and_the_detectors(open_run):
    """The cars table is the long read (the classes the recorder logged per car included); the detectors table
    has each detector's closed intervals, equal to the summary's."""
    from sandbox.io.export import export_tables
    from sandbox.io.readback import read_car_frames

    tables = export_tables(open_run.rrd)
    cars = tables["cars"]
    n = sum(f[2].size for f in open_run.frames)
    assert len(cars["id"]) == n and np.isfinite(cars["y_m"]).all()
    assert cars["class"] == [_class_of(i) for i in cars["id"]]
    assert read_car_frames(open_run.rrd).vehicle_class.tolist() == cars["class"]
    det = tables["detectors"]
    for name, d in open_run.summary["detectors"].items():
        rows = [i for i, v in enumerate(det["detector"]) if v == name]
        assert [det["flow_veh_per_h"][i] for i in rows] == [iv["flow_veh_per_h"] for iv in d["intervals"]], name
    mid = [det["density_veh_per_km"][i] for i, v in enumerate(det["detector"]) if v == "mid"]
    assert mid == [iv["density_veh_per_km"] for iv in open_run.summary["detectors"]["mid"]["intervals"]]


def test_inspect_reports_the_fleet_and_the_detectors(open_run, capsys):
    """Entered, left and on the road equal the summary's; each detector's figures are the summary's; the
    recorded frames agree with the recorder's input."""
    from sandbox.cli.inspect import fleet_from_recording
    from sandbox.io.readback import read_recording

    capsys.readouterr()
    assert main(["inspect", str(open_run.rrd), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    fleet, summary = r["fleet"], open_run.summary
    for k in ("entered", "left", "on_road_at_end"):
        assert fleet[k] == summary["fleet"][k], k
    for name in ("loop_200", "mid"):
        for k in ("flow_veh_per_h", "mean_speed_mps"):
            assert r["detectors"][name][k] == pytest.approx(summary["detectors"][name][k], rel=1e-12), (name, k)
    assert r["detectors"]["mid"]["density_veh_per_km"] == pytest.approx(
        summary["detectors"]["mid"]["density_veh_per_km"], rel=1e-12)
    assert r["detectors"]["loop_200"]["count"] == summary["detectors"]["loop_200"]["count"] > 0
    recorded = fleet_from_recording(read_recording(open_run.rrd))
    last = open_run.frames[-1][2]
    assert recorded["on_road_at_last_frame"] == last.size == summary["fleet"]["on_road_at_end"]
    assert recorded["car_frames"] == sum(f[2].size for f in open_run.frames)
    assert main(["inspect", str(open_run.rrd)]) == 0
    text = capsys.readouterr().out
    f = summary["fleet"]
    assert f"fleet: {f['entered']} entered, {f['left']} left, {f['on_road_at_end']} on the road at the end" in text
    flow = summary["detectors"]["loop_200"]["flow_veh_per_h"]
    assert f"loop_200 (loop at y = 200 m): {summary['detectors']['loop_200']['count']} cars, flow {flow:.0f} veh/h" \
        in text
    assert "mid (section y = 100..250 m): flow" in text and "density" in text


@pytest.fixture
def drawn(monkeypatch):
    """The figures :mod:`sandbox.io.figures` saves, kept open for reading their data."""
    from sandbox.io import figures as F

    figs = []

    def keep(fig, path, **kwargs):
        figs.append(fig)
        Path(path).write_bytes(b"\x89PNG kept open by the test")

    monkeypatch.setattr(F, "save_figure", keep)
    yield figs
    import matplotlib.pyplot as plt

    for f in figs:
        plt.close(f)


def _pyplot_without_close(monkeypatch):
    from sandbox.io import figures as F
    from sandbox.io.plotting import pyplot

    class NoClose:
        def __getattr__(self, name):
            return getattr(pyplot(), name)

        def close(self, *a):
            pass

    monkeypatch.setattr(F, "pyplot", lambda: NoClose())


def test_the_space_time_diagram_draws_each_car_through_its_recorded_points(open_run, tmp_path, drawn, monkeypatch):
    """One collection of segments (gid ``cars``): the segments of a car chain its recorded (t, y) points in time
    order, frame to frame; every car is drawn; the colours are the speeds; and the PNG is written for real."""
    pytest.importorskip("matplotlib")
    from sandbox.io.figures import space_time, space_time_segments
    from sandbox.io.readback import read_recording

    _pyplot_without_close(monkeypatch)
    rec = read_recording(open_run.rrd)
    space_time(rec, tmp_path / "st.png")
    (fig,) = drawn
    (lines,) = [c for ax in fig.axes for c in ax.collections if c.get_gid() == "cars"]
    segs = np.array([np.asarray(s) for s in lines.get_segments()])
    st = space_time_segments(rec)
    assert np.array_equal(segs, st.segments)
    assert np.array_equal(np.asarray(lines.get_array()), st.speed_mps)
    cf = rec.car_frames
    lone = set(cf.ids.tolist()) - set(st.car_id.tolist())  # recorded at one frame only (entered at the end): a dot
    assert all(cf.car_rows(c).size == 1 for c in lone) and len(lone) < 3
    if lone:
        (dots,) = [c for ax in fig.axes for c in ax.collections if c.get_gid() == "lone cars"]
        assert len(dots.get_offsets()) == len(lone)
    # a car that entered and left during the run: its points from the recorder's input, in time order
    cid = int(open_run.frames[len(open_run.frames) // 2][2][0])
    pts = np.array([(t, y[np.flatnonzero(ids == cid)[0]]) for _, t, ids, y, _ in open_run.frames if cid in ids])
    mine = segs[st.car_id == cid]
    assert len(mine) == len(pts) - 1
    assert np.array_equal(mine[:, 0], pts[:-1]) and np.array_equal(mine[:, 1], pts[1:])


def _ring_recording(y: np.ndarray, t: np.ndarray):
    """A synthetic ring recording of 100 m (``ring_length_m``, as the recorder writes on a ring), y given."""
    from sandbox.io.readback import Recording

    z = np.zeros_like(y)
    return Recording(path=Path("/nonexistent/ring.rrd"), complete=True, problems=(),
                     properties={"scenario": "ring", "seed": "1", "ring_length_m": "100.0"},
                     scenario_text="", description="", recording_id="r", app_id="a", ids=np.array([1, 2]),
                     tick=np.arange(t.size), t_s=t, x_m=z + 2.0, y_m=y, vx_mps=z, vy_mps=z + 10.0,
                     levels=np.ones(y.shape, dtype=np.int64), leader_y_m=np.full(t.size, np.nan),
                     leader_vy_mps=np.full(t.size, np.nan), x_f=None, g_y_m=None, g_x_m=None, left_x_m=None,
                     logged_errors={}, events=(), graph_changes={})


def test_on_a_ring_the_position_is_modulo_the_length_and_lines_break_at_the_wrap():
    """A synthetic ring of 100 m: two cars at 10 m/s; every vertex lies in [0, 100), no segment jumps across
    the plot, and each car's line breaks once per lap, whether y is recorded wrapped (as the ring's recorder
    writes it, in [0, L)) or as the arc length travelled."""
    from sandbox.io.figures import ring_length, space_time_segments

    t = np.arange(0.0, 25.0, 1.0)
    travelled = np.column_stack((10.0 * t, 10.0 * t + 50.0))
    rec = _ring_recording(travelled, t)
    assert ring_length(rec) == 100.0
    st = space_time_segments(rec, 100.0)
    assert st.segments[..., 1].min() >= 0 and st.segments[..., 1].max() < 100
    assert np.all(np.abs(np.diff(st.segments[..., 1], axis=1)) <= 10 + 1e-9)  # one frame's travel, never a wrap
    laps = {1: 2, 2: 2}  # car 1 wraps at t = 10, 20; car 2 at t = 5, 15
    for cid, wraps in laps.items():
        assert (st.car_id == cid).sum() == t.size - 1 - wraps
    wrapped = _ring_recording(np.mod(travelled, 100.0), t)
    assert wrapped.car_frames.y_m.max() < 100
    assert np.array_equal(space_time_segments(wrapped, ring_length(wrapped)).segments, st.segments)
    straight = space_time_segments(rec)  # read as a straight road: one unbroken line each
    assert len(straight.segments) == 2 * (t.size - 1)


def test_every_figure_of_an_open_road_reads_the_long_table(open_run, tmp_path, drawn):
    """``laneless figures`` of an open road draws every PNG without building a frames x every-id matrix (the
    formation from each frame's rows, the time plots from the chosen cars' rows), and its formation panels
    show frames with cars on the road."""
    pytest.importorskip("matplotlib")
    from sandbox.io.figures import FIGURES, default_times, write_all
    from sandbox.io.readback import read_recording

    rec = read_recording(open_run.rrd)
    paths = write_all(rec, tmp_path)
    assert [p.stem for p in paths] == list(FIGURES) and not rec.wide_built
    cf = rec.car_frames
    assert all(cf.rows_of_frame(rec.frame_at(t)).stop > cf.rows_of_frame(rec.frame_at(t)).start
               for t in default_times(rec))


def test_inspect_of_an_open_road_cut_short_counts_the_recorded_frames(open_run, tmp_path, capsys):
    """Without the run summary (a file cut short), inspect reports the fleet from the frames it holds: every
    car-frame the recorder was given up to the last readable frame is read or counted as unnamed (its state
    reached the file before its fleet change's ids), the ids read are the recorder's, and the counts are theirs."""
    from sandbox.io.readback import read_car_frames

    data = open_run.rrd.read_bytes()
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(data[: len(data) // 2])
    capsys.readouterr()
    assert main(["inspect", str(cut), "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    fleet = r["fleet"]
    assert not r["complete"] and fleet["source"].startswith("recorded frames")
    held = [f for f in open_run.frames if f[0] <= r["last_tick"]]
    seen = set(np.concatenate([f[2] for f in held]).tolist())
    cf = read_car_frames(cut)
    assert len(cf) + cf.unnamed == sum(f[2].size for f in held) and cf.n_frames == len(held)
    assert set(cf.ids.tolist()) <= seen and 0 < fleet["entered"] == cf.ids.size < open_run.summary["fleet"]["entered"]
    last = cf.id[cf.rows_of_frame(cf.n_frames - 1)]
    assert fleet["on_road_at_end"] == last.size and fleet["left"] == cf.ids.size - last.size
    assert fleet["recorded"]["unnamed_car_frames"] == cf.unnamed
