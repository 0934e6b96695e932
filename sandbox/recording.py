"""Recording to rerun ``.rrd`` files: the only module that imports rerun.

One explicit :class:`rerun.RecordingStream` per run, saved to a file as the
run goes (no viewer is spawned). The entity layout is a contract that tests,
``laneless inspect`` and users rely on:

* timelines ``tick`` (sequence) and ``sim_time`` (duration, seconds);
* ``world``: a static transform that flips y, so travel reads up the screen
  in rerun's 2D view (whose y points down); logged values stay in road
  coordinates (x lateral from the left wall, y along the road);
* ``world/road``: the walls, static;
* ``world/cars``: ``Boxes2D``, one instance per car in ascending id order,
  labels the car ids, class ids the levels (colours per level);
* ``world/leader``: the fictitious leader; ``world/boundary``: the boundary cars;
* ``world/graph/y`` and ``world/graph/x``: influence edges as arrows from
  influencer to influenced;
* ``metrics/<name>``: spacing errors as time series;
* ``events``: contacts and other events as a text log;
* ``scenario``: the scenario's description and file text, static.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .sim import Frame

__all__ = ["METRICS", "RerunRecorder"]

#: Metric entity name -> TheoryErrors field.
METRICS = {
    "level_gap_error_m": "max_level_gap_error_m",
    "lateral_error_m": "max_lateral_error_m",
    "speed_error_mps": "max_speed_error_mps",
    "same_level_spread_m": "max_same_level_spread_m",
}

_LEVEL_COLOURS = [
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
]


def blueprint() -> rrb.Blueprint:
    """The default layout sent with every recording."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(name="Road", origin="/", contents=["/world/**"]),
            rrb.Vertical(
                rrb.TimeSeriesView(name="Spacing errors", origin="/metrics"),
                rrb.TextLogView(name="Events", origin="/events"),
                rrb.TextDocumentView(name="Scenario", origin="/scenario"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


class RerunRecorder:
    """Writes frames of a run to an ``.rrd`` file."""

    def __init__(self, path: str | Path, *, app_id: str, recording_id: str, road_width_m: float,
                 y_range_m: tuple[float, float], car_size_m: tuple[float, float], description: str = "",
                 scenario_text: str = "", properties: dict | None = None, n_levels_hint: int = 10):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        rec = rr.RecordingStream(app_id, recording_id=recording_id, send_properties=False)
        rec.save(str(self.path), default_blueprint=blueprint())
        self.rec = rec
        self._half = np.array([car_size_m[0] / 2, car_size_m[1] / 2], dtype=np.float32)
        self._closed = False
        rec.log("world", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        ctx = [rr.ClassDescription(info=rr.AnnotationInfo(id=i, label=f"level {i}",
                                                          color=_LEVEL_COLOURS[(i - 1) % len(_LEVEL_COLOURS)]))
               for i in range(1, max(n_levels_hint, 10) + 1)]
        rec.log("world", rr.AnnotationContext(ctx), static=True)
        y0, y1 = y_range_m
        rec.log("world/road", rr.LineStrips2D([[(0.0, y0), (0.0, y1)], [(road_width_m, y0), (road_width_m, y1)]],
                                              colors=[(90, 90, 90)], radii=0.5), static=True)
        rec.log("scenario/description", rr.TextDocument(description or "(no description)"), static=True)
        rec.log("scenario/file", rr.TextDocument(f"```yaml\n{scenario_text}\n```", media_type="text/markdown"),
                static=True)
        for name in METRICS:
            rec.log(f"metrics/{name}", rr.SeriesLines(names=name), static=True)
        if properties:
            rec.log("scenario/properties", rr.AnyValues(**{k: str(v) for k, v in properties.items()}), static=True)

    def _time(self, tick: int, t_s: float) -> None:
        self.rec.set_time("tick", sequence=tick)
        self.rec.set_time("sim_time", duration=t_s)

    def frame(self, f: Frame) -> None:
        rec = self.rec
        self._time(f.tick, f.t_s)
        st = f.state
        centers = np.column_stack((st.x, st.y))
        rec.log("world/cars", rr.Boxes2D(centers=centers, half_sizes=np.broadcast_to(self._half, centers.shape),
                                         labels=[str(i) for i in f.ids], class_ids=f.levels))
        rec.log("world/leader", rr.Points2D([(float(np.mean(st.x)), f.leader_y)], radii=1.5,
                                            colors=[(0, 0, 0)], labels=["0"]))
        n = f.ids.shape[0]
        lv = np.arange(1, f.n_levels + 1)
        bl = n + lv
        rec.log("world/boundary", rr.Points2D(np.column_stack((f.node_x[bl], f.node_y[bl])), radii=1.0,
                                              class_ids=lv, labels=[f"B{i}" for i in lv]))
        for axis, g in (("y", f.y_graph), ("x", f.x_graph)):
            origins = np.column_stack((f.node_x[g.src], f.node_y[g.src]))
            # The leader is drawn above the formation's mean x.
            lead = g.src == n
            origins[lead, 0] = float(np.mean(st.x))
            tips = np.column_stack((st.x[g.tgt], st.y[g.tgt]))
            rec.log(f"world/graph/{axis}", rr.Arrows2D(origins=origins, vectors=tips - origins,
                                                       radii=0.15 if axis == "y" else 0.1,
                                                       colors=[(60, 60, 200) if axis == "y" else (200, 60, 60)]))
        for name, attr in METRICS.items():
            rec.log(f"metrics/{name}", rr.Scalars(getattr(f.errors, attr)))

    def event(self, tick: int, t_s: float, text: str, level: str = "INFO") -> None:
        self._time(tick, t_s)
        self.rec.log("events", rr.TextLog(text, level=level))

    def scalars(self, tick: int, t_s: float, values: dict[str, float]) -> None:
        """Log named values as time series ``metrics/<name>`` (a series is declared on first use)."""
        self._time(tick, t_s)
        declared = self.__dict__.setdefault("_declared_series", set(METRICS))
        for name, value in values.items():
            if name not in declared:
                self.rec.log(f"metrics/{name}", rr.SeriesLines(names=name), static=True)
                declared.add(name)
            self.rec.log(f"metrics/{name}", rr.Scalars(float(value)))

    def close(self) -> None:
        """Flush everything and write the file's footer (safe to call twice)."""
        if self._closed:
            return
        self._closed = True
        try:
            self.rec.flush(timeout_sec=30.0)
        finally:
            self.rec.disconnect()
