"""The default rerun blueprint sent with every recording, built in code from the entity layout
(:mod:`sandbox.io.layout`): the road view beside tabs of time series, the event log and the scenario."""

from __future__ import annotations

import rerun.blueprint as rrb

from sandbox.io import layout as L

__all__ = ["blueprint"]


def blueprint(*, road_width_m: float | None = None, view_y_range_m: tuple[float, float] | None = None,
              name: str = "") -> rrb.Blueprint:
    """The default layout sent with every recording.

    ``view_y_range_m`` is the road view's vertical extent in the leader's frame
    as drawn (0 = leader, positive = behind it, i.e. lower on the screen).
    """
    bounds = None
    if road_width_m is not None and view_y_range_m is not None:
        margin = 0.06 * road_width_m
        bounds = rrb.VisualBounds2D(x_range=[-margin, road_width_m + margin], y_range=list(view_y_range_m))
    whole = rrb.TimeAxis(view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.infinite(),
                                                  end=rrb.TimeRangeBoundary.infinite()))
    road = rrb.Spatial2DView(name=f"Road {name}(travel ↑)" if name else "Road (travel ↑)", origin="/",
                             contents=[f"+ {L.WORLD.subtree}"], visual_bounds=bounds)
    errors = rrb.TimeSeriesView(name="Spacing errors", origin=L.METRICS_ROOT.query,
                                contents=[f"+ {L.metric(m).query}" for m in L.METRICS], axis_x=whole)
    log_errors = rrb.TimeSeriesView(name="Spacing errors (log10)", origin=L.LOG10_ROOT.query, axis_x=whole)
    speeds = rrb.TimeSeriesView(name="Speeds", origin=L.SPEEDS.query, axis_x=whole)
    stability = rrb.TimeSeriesView(name="Stability", origin=L.STABILITY.query, axis_x=whole)
    every = rrb.TimeSeriesView(name="All metrics", origin=L.METRICS_ROOT.query, axis_x=whole)
    events = rrb.TextLogView(name="Events", origin=L.EVENTS.query)
    description = rrb.TextDocumentView(name="Scenario", origin=L.DESCRIPTION.query)
    scenario_file = rrb.TextDocumentView(name="Scenario file", origin=L.SCENARIO_FILE.query)
    return rrb.Blueprint(
        rrb.Horizontal(
            road,
            rrb.Vertical(
                rrb.Tabs(errors, log_errors, every, active_tab=0),
                rrb.Tabs(speeds, stability, active_tab=0),
                rrb.Tabs(events, description, scenario_file, active_tab=0),
                row_shares=[3, 3, 2],
            ),
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="expanded"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed"),
    )
