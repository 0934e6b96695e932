"""Laneless driving as a Gymnasium environment (``pip install -e '.[rl]'``): :class:`LanelessEnv`.

Importing this package registers the environment ids below with Gymnasium::

    import gymnasium as gym
    import sandbox.gym  # noqa: F401  (registers the ids)

    env = gym.make("laneless/PaperSteady-v0")

Each id is a shipped scenario with one agent car (see :mod:`sandbox.gym.env` for the observation, the
action, the reward and the episode); ``gym.make(id, agent_car=…, k=…, overrides=(…,))`` configures it.
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - the extra is missing
    raise ImportError("sandbox.gym needs gymnasium: pip install -e '.[rl]' (or pip install 'laneless-sandbox[rl]')"
                      ) from exc

from sandbox.gym.env import EnvConfig, LanelessEnv, Reward

__all__ = ["ENVIRONMENTS", "EnvConfig", "LanelessEnv", "Reward", "register"]

#: Registered id -> (shipped scenario, agent car (None: the last car) or ("source", i): the first car demand
#: source i inserts, what it is).
ENVIRONMENTS = {
    "laneless/PaperSteady-v0": ("paper_steady", None, "the paper's steady formation (Fig. 2)"),
    "laneless/PaperFormationChange-v0": ("paper_formation_change", None,
                                         "the paper's formation change: the graphs switch"),
    "laneless/QuickConvoy-v0": ("quick_convoy", None, "a short convoy: the quickest episode"),
    "laneless/DenseRoad-v0": ("dense_road_1000", None, "1,000 cars on a dense road"),
    "laneless/SugiyamaRing-v0": ("sugiyama_ring", None, "Sugiyama's 22 cars on a 230 m ring, IDM: a jam forms"),
    "laneless/OnRamp-v0": ("on_ramp", ("source", 1), "an on-ramp: the agent is the ramp's first car, merging"),
}


def _make(scenario: str, agent, render_mode: str | None = None, **kwargs) -> LanelessEnv:
    source = agent[1] if isinstance(agent, tuple) else None
    agent_car = None if isinstance(agent, tuple) else agent
    if "agent_car" in kwargs:  # the caller's choice replaces the registered one
        source = None
    cfg = EnvConfig(scenario=scenario, agent_car=kwargs.pop("agent_car", agent_car),
                    agent_source=kwargs.pop("agent_source", source),
                    **{k: tuple(v) if k == "overrides" else v for k, v in kwargs.items()
                       if k in EnvConfig.__dataclass_fields__})
    rest = {k: v for k, v in kwargs.items() if k not in EnvConfig.__dataclass_fields__}
    return LanelessEnv(cfg, render_mode=render_mode, **rest)


def register() -> None:
    """Register :data:`ENVIRONMENTS` with Gymnasium (done on import; again is harmless)."""
    from functools import partial

    for env_id, (scenario, agent, _) in ENVIRONMENTS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=partial(_make, scenario, agent),
                               max_episode_steps=None, disable_env_checker=False)


register()
