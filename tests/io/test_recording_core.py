"""The .rrd of the paper's run, read back with rerun's own reader.

``rerun.chunk.RrdReader(path).stream().collect()`` gives a chunk store;
``store.reader(index="tick", contents=...)`` a datafusion DataFrame (this
needs the ``rerun-sdk[catalog]`` extra). Rerun stores positions as float32:
values are compared at that precision.
"""

from __future__ import annotations

import numpy as np
import pytest

rerun_chunk = pytest.importorskip("rerun.chunk")

CARS = "/world/cars"


@pytest.fixture(scope="module")
def store(paper_steady_run):
    return rerun_chunk.RrdReader(str(paper_steady_run.rrd_path)).stream().collect()


@pytest.fixture(scope="module")
def cars_df(store):
    return store.reader(index="tick", contents=CARS).to_pandas().sort_values("tick").reset_index(drop=True)


def test_timelines_exist(store, cars_df):
    names = {c.name for c in store.schema().index_columns()}
    assert {"tick", "sim_time"} <= names
    assert {"tick", "sim_time"} <= set(cars_df.columns)


def test_final_tick_holds_the_summary_positions(paper_steady_run, cars_df):
    summary = paper_steady_run.summary
    last = cars_df.iloc[-1]
    assert int(last["tick"]) == summary["ticks"]
    assert last["sim_time"].total_seconds() == pytest.approx(summary["sim_time_s"])
    centers = np.stack(last[f"{CARS}:Boxes2D:centers"])
    assert centers.dtype == np.float32
    cars = summary["final"]["cars"]
    expected = np.array([[c["x_m"], c["y_m"]] for c in cars], dtype=np.float64)
    assert centers.shape == expected.shape
    # float32 precision: the logged value is the summary's value rounded to float32.
    assert np.array_equal(centers, expected.astype(np.float32))


def test_one_box_per_car_in_ascending_id_order(paper_steady_run, cars_df, paper_steady_scenario):
    ids = [c["id"] for c in paper_steady_run.summary["final"]["cars"]]
    assert ids == sorted(ids)
    car = paper_steady_scenario.car
    for _, row in cars_df.iterrows():
        labels = list(row[f"{CARS}:Boxes2D:labels"])
        assert labels == [str(i) for i in ids]
        assert len(row[f"{CARS}:Boxes2D:centers"]) == len(ids)
    halves = np.stack(cars_df.iloc[-1][f"{CARS}:Boxes2D:half_sizes"])
    assert np.allclose(halves, [car.width_m / 2, car.length_m / 2])


def test_frames_every_record_every_ticks(paper_steady_run, cars_df, paper_steady_scenario):
    every = paper_steady_scenario.time.record_every
    ticks = cars_df["tick"].to_numpy()
    assert ticks[0] == 0 and ticks[-1] == paper_steady_run.summary["ticks"]
    assert set(range(0, int(ticks[-1]) + 1, every)) <= set(ticks.tolist())
    # sim_time is tick * dt on every frame
    dt = paper_steady_scenario.time.dt_s
    secs = np.array([t.total_seconds() for t in cars_df["sim_time"]])
    assert np.allclose(secs, ticks * dt, atol=1e-6)


def test_metrics_and_world_entities_exist(store):
    paths = set(store.schema().entity_paths())
    for name in ("level_gap_error_m", "lateral_error_m", "speed_error_mps"):
        assert f"/metrics/{name}" in paths, sorted(paths)
    for entity in ("/world/cars", "/world/leader", "/world/road", "/world/graph/y", "/world/graph/x"):
        assert entity in paths, sorted(paths)


def test_final_metrics_match_the_summary(paper_steady_run, store):
    df = store.reader(index="tick", contents="/metrics/**").to_pandas().sort_values("tick")
    th = paper_steady_run.summary["theory"]
    last = df.iloc[-1]
    for name, key in (("level_gap_error_m", "max_level_gap_error_m"), ("lateral_error_m", "max_lateral_error_m"),
                      ("speed_error_mps", "max_speed_error_mps")):
        value = float(np.ravel(last[f"/metrics/{name}:Scalars:scalars"])[0])
        assert value == pytest.approx(th[key], rel=1e-6, abs=1e-12), name


def test_leader_point_on_the_final_tick(paper_steady_run, store):
    df = store.reader(index="tick", contents="/world/leader").to_pandas().sort_values("tick")
    pos = np.stack(df.iloc[-1]["/world/leader:Points2D:positions"])
    assert pos.shape == (1, 2)
    assert pos[0, 1] == np.float32(paper_steady_run.summary["final"]["leader"]["y_m"])


def test_close_releases_the_rerun_stream(tmp_path, paper_steady_scenario):
    """After close() the recorder holds no rerun stream: its finaliser has run inside close (where the run's
    signal handler ignores a late Ctrl-C), not later in the caller's frame (a KeyboardInterrupt there prints
    an "Exception ignored" traceback)."""
    import uuid
    import weakref

    from sandbox.run.assembly import recorder_for

    rec = recorder_for(paper_steady_scenario, tmp_path / "r.rrd", recording_id=str(uuid.uuid4()), command=["t"])
    stream = weakref.ref(rec.rec)
    rec.close()
    assert stream() is None
    rec.close()  # (twice: a no-op)
    assert (tmp_path / "r.rrd").stat().st_size > 0
