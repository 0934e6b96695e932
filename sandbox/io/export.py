"""A recording as plain tables: Parquet, CSV and SUMO FCD XML (``laneless export``).

:func:`export_tables` reads a laneless ``.rrd`` through :func:`sandbox.io.readback.read_recording` (and,
for every logged edge set, the ``world/graph/<axis>`` entity of :mod:`sandbox.io.layout`) and returns
named tables as columns (name -> list or numpy array), in :data:`TABLES` order:

* ``cars``: one row per car per recorded tick (frame-major, ids ascending): time, id, vehicle class,
  position, velocity, box size, level and the per-car theory targets; from the long read
  (:attr:`sandbox.io.readback.Recording.car_frames`), so an open road's table has a row only for the cars on
  the road at each frame, in memory proportional to the car-frames recorded;
* ``frames``: one row per recorded tick: the leader and the spacing errors the run logged
  (``metrics/<name>``, formation-wide maxima);
* ``events``: the event log, one row per event;
* ``graph``: one row per influence edge of every logged edge set (a set is logged at the first frame
  and whenever it changes: each change is a graph switch);
* ``detectors``: one row per detector per aggregation interval, as recorded when the interval closed
  (:func:`detector_rows`), written when the recording holds detectors (an open road's ``detectors:``).

:func:`write_tables` writes them: the first table to ``out``, every other to a sibling
``<stem>-<table><suffix>`` (``run.parquet``, ``run-frames.parquet``, ...). Parquet files carry the
recording's ``scenario/properties`` as schema metadata (key ``laneless``, JSON). :func:`write_fcd`
writes the cars as SUMO floating-car data (``<fcd-export>``). Needs pyarrow only; no rerun to read
the results.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from sandbox.io import layout as L
from sandbox.io.atomic import write_atomic
from sandbox.io.readback import Recording, read_recording, recorded_overrides
from sandbox.io.rrd import RrdStore, arrow_column
from sandbox.model.graphs import NodeLayout

__all__ = ["DETECTOR_MEASURES", "FORMATS", "OPTIONAL_TABLES", "TABLES", "car_rows", "detector_rows", "encode_cars",
           "export_tables", "fcd_text", "sibling", "write_fcd",
           "write_tables"]

#: ``--format`` -> file suffix.
FORMATS = {"parquet": ".parquet", "csv": ".csv", "fcd": ".xml"}
#: The tables, in the order they are written (the first one is ``--out`` itself).
TABLES = ("cars", "frames", "events", "graph", "detectors")
#: Tables written only when they have rows.
OPTIONAL_TABLES = ("detectors",)
#: The SUMO lane every vehicle is placed on in FCD (a laneless road has none: one placeholder lane).
FCD_LANE = "road_0"


def sibling(out: Path, table: str) -> Path:
    """Where ``table`` goes beside ``out``: ``out`` itself for the first table, else ``<stem>-<table><suffix>``."""
    out = Path(out)
    return out if table == TABLES[0] else out.with_name(f"{out.stem}-{table}{out.suffix}")


def _classes(rec: Recording) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Each car's class name, length and width [m], in ``rec.ids`` order: from the recorded scenario (the
    same fleet the run built), else from the stored summary and the ``vehicle_classes`` property, else
    the scenario's ``car:`` size for every car."""
    n = rec.n_cars
    plain_len = float(rec.properties.get("car_length_m") or "nan")
    plain_wid = float(rec.properties.get("car_width_m") or "nan")
    spec = None
    if rec.scenario_text:
        from sandbox.io.scenario import parse_scenario

        try:
            overrides = [f"{k}={v}" for k, v in recorded_overrides(rec.properties).items()]
            spec = parse_scenario(rec.scenario_text, rec.properties.get("source") or "<recording>", overrides,
                                  check_installed=False)
        except Exception:  # noqa: BLE001 - a recording of an older schema: fall back to the summary
            spec = None
    if spec is not None:
        from sandbox.model.vehicles import DEFAULT_CLASS, fleet_car_ids, fleet_for

        fleet = fleet_for(spec)
        if fleet is None:
            return [DEFAULT_CLASS] * n, np.full(n, spec.car.length_m), np.full(n, spec.car.width_m)
        row = {int(c): i for i, c in enumerate(fleet_car_ids(spec))}
        if all(int(c) in row for c in rec.ids):
            idx = np.array([row[int(c)] for c in rec.ids], dtype=np.int64)
            return ([fleet.class_of(i) for i in idx], fleet.length_m[idx].astype(float),
                    fleet.width_m[idx].astype(float))
    per_car = ((rec.summary or {}).get("vehicles") or {}).get("class_per_car") or {}
    sizes = json.loads(rec.properties.get("vehicle_classes") or "{}")
    names = [per_car.get(str(int(c)), "(car)") for c in rec.ids]
    length = np.array([sizes[c][0] if c in sizes else plain_len for c in names], dtype=float)
    width = np.array([sizes[c][1] if c in sizes else plain_wid for c in names], dtype=float)
    return names, length, width


def car_rows(rec: Recording) -> dict:
    """The ``cars`` table from the recording's long read (:attr:`Recording.car_frames`): one row per recorded
    car-frame, so an open road's table holds the cars on the road at each frame and never frames x every id
    (memory and time proportional to the car-frames). Class and box size per car from :func:`_classes` (the
    exact class sizes), or the class the recording logged per car."""
    cf = rec.car_frames
    names, length, width = _classes(rec)
    order = np.argsort(rec.ids, kind="stable")
    col = order[np.clip(np.searchsorted(rec.ids, cf.id, sorter=order), 0, max(rec.n_cars - 1, 0))] \
        if rec.n_cars else np.zeros(0, dtype=np.int64)
    c = cf.columns()
    if cf.vehicle_class is not None:  # logged per car (an open road with classes): its sizes are the boxes'
        cls = [str(v) if v is not None else "(car)" for v in cf.vehicle_class]
        car_len, car_wid = cf.length_m, cf.width_m
    else:
        names_arr = np.asarray(names, dtype=object)
        cls = names_arr[col].tolist() if len(cf) else []
        car_len, car_wid = np.asarray(length, dtype=float)[col], np.asarray(width, dtype=float)[col]
    cars = {"t_s": cf.t_s, "tick": cf.tick, "id": cf.id, "class": cls, "x_m": cf.x_m, "y_m": cf.y_m,
            "vx_mps": cf.vx_mps, "vy_mps": cf.vy_mps, "length_m": car_len, "width_m": car_wid,
            "level": cf.level.astype(np.int64)}
    for k in L.CAR_TARGETS:
        cars[k] = c[k]
    return cars


#: A detector's recorded series (``metrics/detectors/<name>/<measure>``), the ``detectors`` table's columns.
DETECTOR_MEASURES = ("flow_veh_per_h", "mean_speed_mps", "density_veh_per_km")


def detector_rows(rec: Recording) -> dict:
    """The ``detectors`` table: one row per detector per aggregation interval, as the run recorded it when the
    interval closed (``metrics/detectors/<name>/<measure>``, :mod:`sandbox.run.open_observers`): the tick and
    time of that record, the detector, its flow, mean speed and (sections) density; NaN for a measure the
    kind has not. Empty for a recording without detectors."""
    cols: dict[str, list] = {"t_s": [], "tick": [], "detector": [], **{k: [] for k in DETECTOR_MEASURES}}
    root = L.metric("detectors")
    try:
        tb = RrdStore(rec.path).table(L.TICK, root.subtree)
    except Exception:  # noqa: BLE001 - no such entity (a closed platoon, an older recording)
        return cols
    if not tb.num_rows:
        return cols
    ticks = np.asarray(tb.column(L.TICK).to_numpy(), dtype=np.int64)
    times = np.asarray(tb.column(L.SIM_TIME).cast("int64").to_numpy(), dtype=np.float64) / 1e9
    series: dict[str, dict[str, list]] = {}
    prefix = root.query + "/"
    for name in tb.column_names:
        if name.startswith(prefix) and name.endswith(":Scalars:scalars"):
            det, measure = name[len(prefix):].split(":", 1)[0].rsplit("/", 1)
            if measure in DETECTOR_MEASURES:
                series.setdefault(det, {})[measure] = tb.column(name).to_pylist()
    for i in np.argsort(ticks, kind="stable"):
        for det in sorted(series):
            vals = {m: series[det][m][i] for m in series[det]}
            if not any(v for v in vals.values()):
                continue
            cols["t_s"].append(float(times[i]))
            cols["tick"].append(int(ticks[i]))
            cols["detector"].append(det)
            for m in DETECTOR_MEASURES:
                v = vals.get(m)
                cols[m].append(float(v[0]) if v else math.nan)
    return cols


def _graph_rows(rec: Recording) -> dict:
    """Every logged edge set of ``world/graph/y`` and ``world/graph/x``, one row per edge."""
    cols: dict[str, list] = {k: [] for k in ("tick", "t_s", "axis", "switch", "src_node", "src", "tgt_id", "w")}
    try:
        src = RrdStore(rec.path)
    except Exception:  # noqa: BLE001 - read_recording opened it just now; an unreadable file has no graph
        return cols
    nodes = NodeLayout(rec.n_cars)
    for axis in ("y", "x"):
        entity = L.graph(axis)
        tb = src.table(L.TICK, entity.query)
        c = arrow_column(tb, entity.column(L.EDGE_FIELDS[0]))
        if c is None or not tb.num_rows:
            continue
        ticks = tb.column(L.TICK).to_pylist()
        times = tb.column(L.SIM_TIME).cast("int64").to_pylist()
        fields = [tb.column(entity.column(k)).to_pylist() for k in L.EDGE_FIELDS]
        switch = 0
        for i in sorted(range(tb.num_rows), key=lambda i: ticks[i]):
            if fields[0][i] is None:
                continue
            for s, t, w in zip(fields[0][i], fields[1][i], fields[2][i]):
                cols["tick"].append(int(ticks[i]))
                cols["t_s"].append(times[i] / 1e9)
                cols["axis"].append(axis)
                cols["switch"].append(switch)
                cols["src_node"].append(int(s))
                cols["src"].append(str(nodes.label(int(s), rec.ids)))
                cols["tgt_id"].append(int(t))
                cols["w"].append(float(w))
            switch += 1
    return cols


def export_tables(recording: str | Path | Recording) -> dict[str, dict]:
    """The recording's tables (:data:`TABLES`), each as column name -> values."""
    rec = recording if isinstance(recording, Recording) else read_recording(recording)
    f = rec.n_frames
    cars = car_rows(rec)
    frames = {"t_s": rec.t_s, "tick": rec.tick, "leader_y_m": rec.leader_y_m, "leader_vy_mps": rec.leader_vy_mps}
    for k in L.METRICS:
        frames[k] = rec.logged_errors.get(k, np.full(f, np.nan))
    events = {"tick": [e.tick for e in rec.events], "t_s": [e.t_s for e in rec.events],
              "severity": [e.level for e in rec.events], "text": [e.text for e in rec.events]}
    return {"cars": cars, "frames": frames, "events": events, "graph": _graph_rows(rec),
            "detectors": detector_rows(rec)}


_TYPES = {"tick": "int64", "id": "int64", "level": "int64", "switch": "int64", "src_node": "int64",
          "tgt_id": "int64", "class": "string", "axis": "string", "src": "string", "severity": "string",
          "text": "string", "detector": "string"}


def _arrow(columns: dict, metadata: dict | None = None):
    import pyarrow as pa

    arrays = {}
    for k, v in columns.items():
        kind = _TYPES.get(k, "float64")
        arrays[k] = pa.array(list(v) if not isinstance(v, np.ndarray) else v,
                             type=pa.string() if kind == "string" else getattr(pa, kind)())
    table = pa.table(arrays)
    if metadata:
        table = table.replace_schema_metadata({"laneless": json.dumps(metadata)})
    return table


def _encode(columns: dict, fmt: str, metadata: dict | None) -> bytes:
    table = _arrow(columns, metadata)
    buf = io.BytesIO()
    if fmt == "parquet":
        import pyarrow.parquet as pq

        pq.write_table(table, buf, compression="zstd")
    else:
        import pyarrow.csv as pacsv

        pacsv.write_csv(table, buf)
    return buf.getvalue()


def write_tables(tables: dict[str, dict], out: str | Path, fmt: str, properties: dict | None = None) -> list:
    """Write each table (``parquet`` or ``csv``) to ``out`` and its siblings, atomically; returns (path, table,
    rows) of the files written. Optional tables without rows are skipped."""
    written = []
    for name in TABLES:
        cols = tables.get(name)
        if cols is None:
            continue
        rows = len(next(iter(cols.values()))) if cols else 0
        if name in OPTIONAL_TABLES and rows == 0:
            continue
        path = sibling(Path(out), name)
        write_atomic(path, _encode(cols, fmt, {"table": name, "properties": properties or {}}))
        written.append((path, name, rows))
    return written


def _num(v: float) -> str:
    return repr(float(v)) if math.isfinite(v) else "nan"


def fcd_text(tables: dict[str, dict]) -> str:
    """The ``cars`` table as SUMO floating-car data: one ``<timestep>`` per recorded tick, one ``<vehicle>``
    per car. SUMO's x, y are the road's (x across from the left wall, y along the road: travel is north);
    ``angle`` is SUMO's heading (degrees clockwise from north) of the velocity; ``pos`` is y; every car is
    on the placeholder lane :data:`FCD_LANE`."""
    c = tables["cars"]
    t, ids, cls = c["t_s"], c["id"], c["class"]
    x, y, vx, vy = c["x_m"], c["y_m"], c["vx_mps"], c["vy_mps"]
    angle = np.degrees(np.arctan2(vx, vy)) % 360.0
    speed = np.hypot(vx, vy)
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           '<fcd-export xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
           'xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/fcd_file.xsd">']
    i, total = 0, len(ids)
    while i < total:
        j = i
        while j < total and t[j] == t[i]:
            j += 1
        out.append(f'    <timestep time="{float(t[i]):.6f}">')
        for k in range(i, j):
            out.append(f'        <vehicle id="{int(ids[k])}" x="{_num(x[k])}" y="{_num(y[k])}" '
                       f'angle="{_num(angle[k])}" type={quoteattr(str(cls[k]))} speed="{_num(speed[k])}" '
                       f'pos="{_num(y[k])}" lane="{FCD_LANE}" slope="0.00"/>')
        out.append("    </timestep>")
        i = j
    out.append("</fcd-export>")
    return "\n".join(out) + "\n"


def encode_cars(tables: dict[str, dict], fmt: str, properties: dict | None = None) -> bytes:
    """The ``cars`` table alone as the bytes of one file (``parquet``, ``csv`` or ``fcd``): for a stream."""
    if fmt == "fcd":
        return fcd_text(tables).encode("utf-8")
    return _encode(tables["cars"], fmt, {"table": "cars", "properties": properties or {}})


def write_fcd(tables: dict[str, dict], out: str | Path) -> list:
    """Write the FCD XML (:func:`fcd_text`) to ``out`` atomically; returns [(path, "cars", rows)]."""
    write_atomic(Path(out), fcd_text(tables))
    return [(Path(out), "cars", len(tables["cars"]["id"]))]
