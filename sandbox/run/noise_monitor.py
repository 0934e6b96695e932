"""The measured spread of a formation under sensor noise, beside the linear prediction.

:class:`NoiseObserver` is active only when ``sensing.noise`` is on (:func:`noise_observers`).
After a settle time, the second half of the run (ticks with ``t >= time.duration_s / 2``: the
scenario should start at or settle to its equilibrium within the first half), it accumulates per
car the variance over time of its Y gap to the leader (``leader_y - y``) and of its lateral
position ``x``: the steady spread around where the car sits on average.

The prediction is :func:`sandbox.model.string_stability.formation_noise_covariance` on the nominal
reduced Laplacian of each axis (:func:`sandbox.model.analysis.reduced_laplacian` of the graph at the
window's first tick) with the axis's gains and, per car, ``sum_j w_ij^2`` over its in-edges
(:func:`sandbox.model.measurement.squared_in_weights`): the per-tick map of eq. (2) / eq. (4)
driven by ``u_i = sum_j w_ij (k n_p,ij + b n_v,ij)``, each edge's noise independent, with the run's
reaction and neighbour-only delays in whole ticks (the delayed per-tick map,
:func:`sandbox.model.delay.delayed_map`), and with ``sensing.dropout`` the re-split weights' exact
moments (:func:`sandbox.model.measurement.dropout_moments`: the mean graph, ``E[sum_j w'_ij^2]``, and
the weights' fluctuation as a state-dependent white term, ``formation_noise_covariance``'s
``weight_cov``). The prediction assumes a fixed nominal graph; the summary counts the graph
switches inside the window. A state of more than :data:`MAX_PREDICTED_DIM` dimensions (``2n``
without delays, ``n (d_r + d_s + 2)`` with them) gets the measurement only (the covariance is a
dense Lyapunov solve).

Streams ``metrics/noise/{y,x}_std_m`` (the RMS over cars of the measured std so far) and
``metrics/noise/{y,x}_predicted_std_m`` on the recorded frames. Summary key ``noise``.
"""

from __future__ import annotations

import math

import numpy as np

from sandbox.model.analysis import reduced_laplacian
from sandbox.model.graphs import Graph
from sandbox.model.measurement import dropout_moments, squared_in_weights
from sandbox.model.string_stability import formation_noise_covariance
from sandbox.run.records import TickView
from sandbox.run.sink import NullSink, Sink
from sandbox.spec.scenario import Delays, LawSpec, SensingSpec, TimeSpec

__all__ = ["MAX_PREDICTED_CARS", "MAX_PREDICTED_DIM", "NoiseObserver", "noise_observers", "predicted_variance"]

#: Above this many cars the prediction (a dense 2n x 2n discrete Lyapunov solve) is skipped.
MAX_PREDICTED_CARS = 400
#: Above this state dimension (``n (d_r + d_s + 2)``) the prediction is skipped.
MAX_PREDICTED_DIM = 2 * MAX_PREDICTED_CARS


def noise_observers(sensing: SensingSpec, laws: LawSpec, time: TimeSpec, sink: Sink | None = None, *,
                    delays: Delays) -> list:
    """``[NoiseObserver(...)]`` when the scenario has sensor noise on the consensus laws, else ``[]``."""
    if not sensing.noise.on or laws.y.model != "consensus" or laws.x.model != "consensus":
        return []
    return [NoiseObserver(sensing, laws, time, sink, delays=delays)]


def predicted_variance(g: Graph, n: int, b: float, k: float, dt_s: float, substeps: int, sigma_p_m: float,
                       sigma_v_mps: float, dropout: float = 0.0, reaction_ticks: int = 0,
                       sensing_ticks: int = 0) -> np.ndarray:
    """Per-car steady variance of the position error on the nominal graph ``g`` (module docstring):
    :func:`formation_noise_covariance` with the delays and, at ``dropout > 0``, the re-split weights'
    moments. Raises ``ValueError`` when there is no steady state or the moments are not enumerated."""
    if dropout > 0:
        mom = dropout_moments(g, dropout, n)
        g, squared, cov = mom.mean, mom.squared, mom.cov
    else:
        squared, cov = squared_in_weights(g, n), ()
    P = formation_noise_covariance(reduced_laplacian(g, n), b, k, dt_s, substeps, sigma_p_m, sigma_v_mps,
                                   squared, reaction_ticks, sensing_ticks, cov)
    return np.diag(P)[:n].copy()


class _Spread:
    """Per-car running variance over ticks, shifted by the first sample (no cancellation)."""

    def __init__(self, first: np.ndarray):
        self.ref = first.copy()
        self.s = np.zeros_like(first)
        self.ss = np.zeros_like(first)
        self.n = 0

    def add(self, v: np.ndarray) -> None:
        d = v - self.ref
        self.s += d
        self.ss += d * d
        self.n += 1

    def var(self) -> np.ndarray:
        if self.n < 2:
            return np.full_like(self.s, np.nan)
        mean = self.s / self.n
        return np.maximum(self.ss / self.n - mean * mean, 0.0) * (self.n / (self.n - 1))


def _rms(v: np.ndarray) -> float:
    """sqrt(mean(v)) of per-car variances: the formation's pooled std."""
    return float(math.sqrt(float(np.mean(v)))) if v.size else math.nan


class NoiseObserver:
    """Measured vs predicted steady spread under ``sensing.noise`` (module docstring)."""

    def __init__(self, sensing: SensingSpec, laws: LawSpec, time: TimeSpec, sink: Sink | None = None, *,
                 delays: Delays):
        self.sensing, self.laws, self.time = sensing, laws, time
        self.sink = sink or NullSink()
        self.settle_s = time.duration_s / 2
        self.every = time.record_every
        self.spread: dict[str, _Spread] = {}
        self.predicted: dict[str, np.ndarray | None] = {}
        self.graphs: dict[str, Graph] = {}
        self.switches = {"y": 0, "x": 0}
        self.start_t_s: float | None = None
        self.end_t_s: float | None = None
        self.ids: np.ndarray | None = None
        self.skipped = ""
        self.reaction_ticks, self.sensing_ticks = delays.reaction_ticks, delays.sensing_ticks

    def _predict(self, axis: str, g: Graph, n: int) -> np.ndarray | None:
        """Per-car predicted variance of the axis's position error (``formation_noise_covariance``)."""
        depth = self.reaction_ticks + self.sensing_ticks
        if n > MAX_PREDICTED_CARS or n * (depth + 2) > MAX_PREDICTED_DIM:
            self.skipped = (f"more than {MAX_PREDICTED_CARS} cars: no prediction (dense Lyapunov solve)"
                            if n > MAX_PREDICTED_CARS else
                            f"{n} cars with {depth} tick(s) of delay: a state of {n * (depth + 2)} > "
                            f"{MAX_PREDICTED_DIM} dimensions, no prediction (dense Lyapunov solve)")
            return None
        law = self.laws.y if axis == "y" else self.laws.x
        noise = self.sensing.noise
        try:
            return predicted_variance(g, n, law.b, law.k, self.time.dt_s, self.time.substeps, noise.position_m,
                                      noise.speed_mps, self.sensing.dropout, self.reaction_ticks, self.sensing_ticks)
        except ValueError as exc:  # unstable, not mean-square stable, or too many in-edges to enumerate
            self.skipped = f"the {axis} axis: {exc}: no steady spread predicted"
            return None

    def on_tick(self, view: TickView) -> None:
        if view.t_s < self.settle_s - 1e-9 * max(1.0, self.settle_s):
            return
        st = view.state
        gap, x = view.leader_y - st.y, st.x
        if not self.spread:  # the window's first tick: the nominal graphs of the prediction
            n = int(view.ids.shape[0])
            self.ids, self.start_t_s = view.ids.copy(), view.t_s
            self.spread = {"y": _Spread(gap), "x": _Spread(x)}
            self.graphs = {"y": view.sensed.y, "x": view.sensed.x}
            self.predicted = {a: self._predict(a, g, n) for a, g in self.graphs.items()}
        else:
            self.switches["y"] += bool(view.y_changed)
            self.switches["x"] += bool(view.x_changed)
        self.spread["y"].add(gap)
        self.spread["x"].add(x)
        self.end_t_s = view.t_s
        if view.tick % self.every == 0 or view.last:
            values = {}
            for a in ("y", "x"):
                if self.spread[a].n >= 2:
                    values[f"noise/{a}_std_m"] = _rms(self.spread[a].var())
                if self.predicted[a] is not None:
                    values[f"noise/{a}_predicted_std_m"] = _rms(self.predicted[a])
            if values:
                self.sink.scalars(view.tick, view.t_s, values)

    def summary(self) -> dict:
        noise = self.sensing.noise
        out: dict = {"position_m": noise.position_m, "speed_mps": noise.speed_mps, "settle_s": self.settle_s,
                     "window_s": [self.start_t_s, self.end_t_s], "rule": "second half of the run (t >= duration/2)"}
        if not self.spread:  # the same keys as a measured run (a sweep's one-tick probe lists them), no values
            empty = {a: {"measured_std_m": None, "graph_switches_in_window": 0, "quantity": q, "per_car": {},
                         "predicted_std_m": None, "ratio": None}
                     for a, q in (("y", "leader_y - y per car"), ("x", "x per car"))}
            return {"noise": {**out, "samples": 0, "axes": empty, "assumes": None}}
        axes = {}
        for a in ("y", "x"):
            var = self.spread[a].var()
            pred = self.predicted[a]
            d: dict = {"measured_std_m": _rms(var), "graph_switches_in_window": self.switches[a],
                       "quantity": "leader_y - y per car" if a == "y" else "x per car"}
            per_car = {str(int(i)): {"measured_std_m": float(math.sqrt(v))} for i, v in zip(self.ids, var)}
            if pred is not None:
                d["predicted_std_m"] = _rms(pred)
                d["ratio"] = d["measured_std_m"] / d["predicted_std_m"] if d["predicted_std_m"] > 0 else None
                for (key, rec), p in zip(per_car.items(), pred):
                    rec["predicted_std_m"] = float(math.sqrt(p))
            d["per_car"] = per_car
            axes[a] = d
        p = self.sensing.dropout
        out.update(samples=self.spread["y"].n, axes=axes, assumes=None,
                   prediction="string_stability.formation_noise_covariance on the nominal reduced Laplacian at "
                              "the window's first tick, sum_j w_ij^2 per car"
                              + (f", reaction delay {self.reaction_ticks} and neighbour-only delay "
                                 f"{self.sensing_ticks} tick(s)" if self.reaction_ticks or self.sensing_ticks
                                 else "")
                              + (f", dropout {p:g} (the re-split weights' exact moments: mean graph, "
                                 "E[sum_j w'_ij^2] and their fluctuation)" if p > 0 else ""),
                   delay_ticks={"reaction": self.reaction_ticks, "sensing": self.sensing_ticks})
        if self.skipped:
            out["prediction_skipped"] = self.skipped
        return {"noise": out}
