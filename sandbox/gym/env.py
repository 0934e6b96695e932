"""A learning car among law-driven traffic: :class:`LanelessEnv`, a Gymnasium environment over the same tick.

One car of a scenario (``agent_car``) is driven by the agent; every other car by the scenario's laws. A step
is one tick of :class:`sandbox.run.tick.Pipeline`, the tick ``laneless run`` steps, taken in its two halves:
``perceive`` (snapshot, sense, graphs, observers, recording) gives the observation; the laws ``propose`` every
car's command; the agent's action replaces its car's, and ``commit`` clips it at the car's class limits
through the same code that clips a law's command (:mod:`sandbox.run.saturation`); ``advance`` applies the
forces and steps pymunk. So an agent that returns exactly what the law proposed for its car
(``info["law_command"]``) reproduces the law-driven run bit for bit.

Observation (a ``Dict``, float64 unless said)::

    own      (4,)    the agent car's x_m (across the road), vx_mps, vy_mps, level (hops from the leader)
    y_cone   (K, 4)  the K nearest cars in its Y cone (120 deg forward by default): dx, dy, dvx, dvy
    y_mask   (K,)    int8, 1 where a row of y_cone holds a car (rows nearest first, zero padded)
    x_cone   (K, 4)  the same for its X cone (180 deg: ahead and level with it)
    x_mask   (K,)    int8

Action: ``Box(2,)`` float64, the car's ``(ay, ax)`` [m/s^2] (along, across the road), bounded by the
widest of the scenario's vehicle class limits (``max_accel``, ``max_brake``, ``max_lateral_accel``;
without finite limits ``max_accel_mps2`` of the config), and clipped at the car's own class's limits by
the code that clips a law's command.

Reward (:class:`Reward`, every weight configurable; the default in brackets): ``- speed
((vy - v_ref)/v_ref)^2`` [1.0] (v_ref the leader's speed; on a ring the fleet's mean) ``- spacing (e_y^2 + e_x^2)/g^2`` [0.1], the paper's errors of the
car's level (e_y: the level ahead's mean y, or the leader's, minus its y minus g_y/W, on a ring the arc
gap to the car ahead minus L/N; e_x: x - left wall - g_x x_f; g = g_y/W, on a ring L/N) ``- comfort (ay^2 + ax^2)`` [0.01] ``- contact`` [100] on a contact of the agent's car
``- off_road`` [100] when it leaves the road (as the contact guard judges it: past a wall by its tolerance).
Terminated on a contact involving the agent's car, on its leaving the road, or on its leaving an open road
through an exit (its trip done, no penalty); truncated at the scenario's duration.

Observers: every one of ``laneless run`` (contacts, near misses, detectors, the live theory), but the
ideal twin, which predicts every car under the law (the agent's car is not).

``info``: ``t_s``, ``tick``, ``law_command`` (what the scenario's laws would command the agent's car this
tick), ``contacts`` (this step's contacts of the agent's car), ``theory`` (the live monitor's verdict for
the law-driven cars: which checks fail now, with the agent's car an outside input, as a driven leader or a
lane-changing car is: its motion moves the others' equilibrium, it is not part of the law's system), and
at the end ``summary`` (the run summary, as ``laneless run --summary`` writes it, without its wall-clock
``performance`` section, so that one seed gives one ``info``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sandbox.model.cone_view import cone_view
from sandbox.run.api import Run, load_scenario
from sandbox.run.assembly import observers_for, recorder_for
from sandbox.run.guards import ContactGuard
from sandbox.run.ideal_twin import IdealTwinObserver
from sandbox.run.theory import TheoryMonitor

__all__ = ["EnvConfig", "LanelessEnv", "Reward"]


@dataclass(frozen=True)
class Reward:
    """The weights of the reward's terms (see the module's docstring); 0 switches a term off."""

    speed: float = 1.0
    spacing: float = 0.1
    comfort: float = 0.01
    contact: float = 100.0
    off_road: float = 100.0


@dataclass(frozen=True)
class EnvConfig:
    """What an environment runs: a scenario (a shipped name, a path or YAML text), ``--set`` style
    ``overrides``, the agent's car id (None: the car with the highest id, the last of the formation),
    ``k`` cars per cone, the reward, the action bound of a car without class limits, the live theory."""

    scenario: str = "paper_steady"
    overrides: tuple[str, ...] = ()
    agent_car: int | None = None
    agent_source: int | None = None
    """On an open road: the agent drives the first car that demand source ``agent_source`` inserts (the
    environment steps the law-driven traffic until it enters); ``agent_car`` then must be None."""
    k: int = 6
    reward: Reward = field(default_factory=Reward)
    max_accel_mps2: float = 5.0
    theory: bool = True


class LanelessEnv(gym.Env):
    """One agent car among the scenario's law-driven cars (see the module's docstring)."""

    metadata = {"render_modes": ["rrd", "rgb_array"], "render_fps": 10}

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None,
                 recording: str | Path | None = None, **kwargs: Any):
        cfg = config if config is not None else EnvConfig()
        if kwargs:
            cfg = EnvConfig(**{**cfg.__dict__, **kwargs})
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None (got {render_mode!r})")
        self.config, self.render_mode = cfg, render_mode
        self.recording = Path(recording) if recording is not None else Path("recordings/gym.rrd")
        scn = load_scenario(cfg.scenario, cfg.overrides)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / (scn.time.dt_s * scn.time.record_every))}
        self._agent = cfg.agent_car
        self._run: Run | None = None
        self._scenario = scn
        probe = Run(scn, theory=False)
        pipe = probe.pipeline
        if cfg.agent_source is not None:
            if cfg.agent_car is not None or pipe.open is None or not 0 <= cfg.agent_source < len(scn.demand):
                raise ValueError(f"agent_source {cfg.agent_source} needs an open road with that demand source "
                                 f"({len(scn.demand)} sources) and no agent_car")
        elif self._agent is None:
            if pipe.ids.size == 0:
                raise ValueError(f"{cfg.scenario} starts with no car: give agent_source (a demand source's first car)")
            self._agent = int(pipe.ids.max())
        elif int(self._agent) not in set(pipe.ids.tolist()):
            raise ValueError(f"agent_car {self._agent} is not a car of {cfg.scenario} (ids {pipe.ids.min()}.."
                             f"{pipe.ids.max()})")
        low, high = self._limits(pipe)
        self.action_space = spaces.Box(low=low, high=high, dtype=np.float64)
        k = cfg.k
        inf = np.inf
        self.observation_space = spaces.Dict({
            "own": spaces.Box(-inf, inf, shape=(4,), dtype=np.float64),
            "y_cone": spaces.Box(-inf, inf, shape=(k, 4), dtype=np.float64),
            "y_mask": spaces.MultiBinary(k),
            "x_cone": spaces.Box(-inf, inf, shape=(k, 4), dtype=np.float64),
            "x_mask": spaces.MultiBinary(k),
        })
        probe.end("probe")

    # -- the spaces ---------------------------------------------------------

    def _limits(self, pipe) -> tuple[np.ndarray, np.ndarray]:
        """The action bounds: the widest of the scenario's class limits (the agent car's class may depend on
        the seed of a class mix; its own limits clip it in :meth:`step`), else ``max_accel_mps2``."""
        m = self.config.max_accel_mps2
        f = pipe.fleet

        def widest(v) -> float:
            v = np.asarray(v, dtype=float)
            return float(v[np.isfinite(v)].max()) if np.isfinite(v).all() else m

        up, brake, lat = (m, m, m) if f is None else (widest(f.max_accel_mps2), widest(f.max_brake_mps2),
                                                      widest(f.max_lateral_accel_mps2))
        return np.array([-brake, -lat]), np.array([up, lat])

    def _row(self, pipe) -> int | None:
        hit = np.flatnonzero(pipe.ids == self._agent)
        return int(hit[0]) if hit.size else None

    # -- the episode --------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if self._run is not None:
            self._run.end("reset")
        overrides = self.config.overrides + ((f"seed={int(seed)}",) if seed is not None else ())
        scn = load_scenario(self.config.scenario, overrides)
        rec = recorder_for(scn, self.recording if self.render_mode == "rrd" else None)
        # Every observer of laneless run but the ideal twin, which predicts every car under the law (the
        # agent's car is not).
        obs = [o for o in observers_for(scn, rec, theory=self.config.theory) if not isinstance(o, IdealTwinObserver)]
        self._run = Run(scn, rec, observers=obs)
        self._pipe = pipe = self._run.pipeline
        self._theory = next((o for o in pipe.observers if isinstance(o, TheoryMonitor)), None)
        self._guard = next((o for o in pipe.observers if isinstance(o, ContactGuard)), None)
        self._going = pipe.perceive()
        if self.config.agent_source is not None:  # the law-driven traffic until the source's first car enters
            self._agent = None
            while self._going and self._agent is None:
                pipe.commit(*pipe.propose())
                pipe.advance()
                self._going = pipe.perceive()
                self._agent = pipe.open.first_of_source.get(self.config.agent_source)
            if self._agent is None:
                raise RuntimeError(f"demand source {self.config.agent_source} inserted no car before the end")
        self._proposed = pipe.propose() if self._going else (pipe.ay, pipe.ax)
        self._done = False
        return self._observation(), self._info([])

    def step(self, action):
        if self._run is None or self._done:
            raise RuntimeError("step() after the episode ended: call reset()")
        pipe = self._pipe
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(2), self.action_space.low, self.action_space.high)
        row = self._row(pipe)
        ay, ax = self._proposed
        if row is not None:
            ay, ax = np.array(ay, dtype=float, copy=True), np.array(ax, dtype=float, copy=True)
            ay[row], ax[row] = a[0], a[1]
        try:
            pipe.commit(ay, ax)
            applied = (float(pipe.ay[row]), float(pipe.ax[row])) if row is not None else (0.0, 0.0)
            seen = len(pipe.contacts)
            pipe.advance()
            self._going = pipe.perceive()
        except BaseException as exc:
            self._done = True
            self._run.end("fault", str(exc))
            raise
        mine = [c for c in pipe.contacts[seen:] if self._agent in (c["a"], c["b"])]
        row = self._row(pipe)
        exited = row is None  # it left through an exit of an open road: its trip is done, no penalty
        off = not exited and self._off_road(pipe, row)
        terminated = bool(mine) or off or exited
        truncated = not self._going and not terminated
        reward = self._reward(pipe, row, applied, bool(mine), off)
        if self._going and not terminated:
            self._proposed = pipe.propose()
        info = self._info(mine)
        if terminated or truncated:
            self._done = True
            status = ("completed" if truncated else "terminated: contact" if mine
                      else "terminated: off road" if off else "terminated: left by an exit")
            summary = self._run.end(status).summary()
            summary.pop("performance", None)  # wall-clock timings: one seed, one info (the recording keeps them)
            info["summary"] = summary
        return self._observation(), reward, terminated, truncated, info

    def close(self):
        if self._run is not None and not self._done:
            self._run.end("closed")
        self._run = None

    # -- what the agent sees and gets ---------------------------------------

    def _observation(self) -> dict:
        pipe, k = self._pipe, self.config.k
        row = self._row(pipe)
        if row is None:  # the car has left (an open road's exit): nothing to see
            z = np.zeros((k, 4))
            return {"own": np.zeros(4), "y_cone": z, "y_mask": np.zeros(k, dtype=np.int8), "x_cone": z.copy(),
                    "x_mask": np.zeros(k, dtype=np.int8)}
        st, s, p = pipe.state, self._scenario.sensing, pipe.params
        yv, xv = cone_view(row, st.x, st.y, st.vx, st.vy, k=k, y_cone_deg=s.y.cone_deg, y_range_m=s.y.range_m,
                           x_cone_deg=s.x.cone_deg, x_range_m=s.x.range_m, level_tol_m=p.level_tol_m,
                           period_m=self._scenario.road.ring_length_m)
        level = float(pipe.sensed.levels[row]) if pipe.sensed is not None else 1.0
        own = np.array([st.x[row], st.vx[row], st.vy[row], level])
        return {"own": own, "y_cone": yv.relative, "y_mask": yv.mask, "x_cone": xv.relative, "x_mask": xv.mask}

    def _off_road(self, pipe, row: int) -> bool:
        """Off the road as the contact guard judges it (past the walls by its tolerance; ramps included)."""
        if self._guard is not None:
            return self._agent in self._guard.off_road
        st, tr = pipe.state, pipe.traffic
        x = float(st.x[row])
        return not (float(tr.left_x[row]) <= x <= float(tr.right_x[row]))

    def _errors(self, pipe, row: int) -> tuple[float, float, float]:
        """The paper's spacing errors of the agent's car for its level (e_y, e_x) and the level gap g_y/W;
        on a ring (no leader, no levels: docs/rings.md) e_y is the arc gap to the car ahead minus L/N."""
        st, tr, scn = pipe.state, pipe.traffic, self._scenario
        W = scn.laws.W
        if scn.road.is_ring:
            L, n = float(scn.road.ring_length_m), st.y.shape[0]
            ahead = (st.y - st.y[row]) % L
            ahead[row] = L
            e_x = float(st.x[row]) - float(tr.left_x[row]) - float(scn.laws.x.g_m) * float(tr.x_f[row])
            return float(ahead.min()) - L / n, e_x, L / n
        gap = float(np.asarray(tr.g_y, dtype=float)[row]) / W if np.ndim(tr.g_y) else float(tr.g_y) / W
        levels = pipe.sensed.levels if pipe.sensed is not None else np.ones(st.y.shape[0], dtype=np.int64)
        lv = int(levels[row])
        above = levels == lv - 1
        front = float(pipe.leader_y) if lv <= 1 or not above.any() else float(st.y[above].mean())
        e_y = front - float(st.y[row]) - gap
        e_x = float(st.x[row]) - float(tr.left_x[row]) - float(scn.laws.x.g_m) * float(tr.x_f[row])
        return e_y, e_x, gap

    def _reward(self, pipe, row: int | None, applied: tuple[float, float], contact: bool, off: bool) -> float:
        w = self.config.reward
        r = -(w.contact * contact + w.off_road * off)
        if row is None:
            return float(r)
        # The speed to track: the leader's (on a ring, which has none, the fleet's mean speed).
        vref = float(pipe.state.vy.mean()) if self._scenario.road.is_ring else float(pipe.v0)
        r -= w.speed * ((float(pipe.state.vy[row]) - vref) / (abs(vref) or 1.0)) ** 2
        e_y, e_x, gap = self._errors(pipe, row)
        r -= w.spacing * (e_y * e_y + e_x * e_x) / max(gap * gap, 1e-9)
        r -= w.comfort * (applied[0] ** 2 + applied[1] ** 2)
        return float(r)

    def _info(self, contacts: list) -> dict:
        pipe = self._pipe
        row = self._row(pipe)
        ay, ax = self._proposed
        law = (float(ay[row]), float(ax[row])) if row is not None and self._going else None
        theory = None
        if self._theory is not None:
            theory = {"analysed": self._theory.pair is not None, "failing": dict(self._theory._failing),
                      "agent": "an outside input (as a driven leader or a lane-changing car)"}
        return {"t_s": pipe.t_s, "tick": pipe.tick_index, "law_command": law, "contacts": contacts,
                "theory": theory}

    # -- rendering ----------------------------------------------------------

    def render(self):
        if self.render_mode != "rgb_array":
            return None  # "rrd": the recording is written as the run goes
        from sandbox.io.frame_image import formation_rgb

        pipe, scn = self._pipe, self._scenario
        st = pipe.state
        n = st.x.shape[0]
        f = pipe.fleet
        widths = np.full(n, scn.car.width_m) if f is None else f.width_m
        lengths = np.full(n, scn.car.length_m) if f is None else f.length_m
        levels = pipe.sensed.levels if pipe.sensed is not None else np.ones(n, dtype=np.int64)
        row = self._row(pipe)
        return formation_rgb(st.x, st.y, widths, lengths, levels, scn.road.width_m, highlight=row,
                             centre_y_m=float(st.y[row]) if row is not None else None)
