"""sandbox.gym (issue 25): the environments pass Gymnasium's checker, an agent that returns the law's own
command reproduces the law-driven run bit for bit, one seed gives one episode, and the agent's command is
clipped at its class's limits by the same code as a law's."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import sandbox  # noqa: E402
import sandbox.gym as sgym  # noqa: E402

SHORT = ("time.duration_s=3",)


@pytest.mark.parametrize("env_id", sorted(sgym.ENVIRONMENTS))
def test_every_registered_environment_passes_the_checker(env_id, recwarn):
    overrides = {"laneless/DenseRoad-v0": (*SHORT, "formation.levels=4"),
                 "laneless/OnRamp-v0": ("time.duration_s=20",)}.get(env_id, SHORT)  # (the ramp's first car)
    env = gym.make(env_id, overrides=overrides)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.close()


def _states(run_state):
    return np.concatenate([run_state.x_m, run_state.y_m, run_state.vx_mps, run_state.vy_mps])


def test_an_agent_returning_the_laws_command_reproduces_the_law_driven_run():
    # paper_formation_change: the graphs switch while the agent's car (the last) follows the law.
    overrides = ("time.duration_s=20",)
    env = sgym.LanelessEnv(sgym.EnvConfig(scenario="paper_formation_change", overrides=overrides))
    obs, info = env.reset()
    run = sandbox.Run(sandbox.load_scenario("paper_formation_change", overrides))
    agent_row = int(np.flatnonzero(run.pipeline.ids == env._agent)[0])
    steps = 0
    while True:
        assert run.step()
        obs, _, term, trunc, info_next = env.step(np.array(info["law_command"]))
        st = env.unwrapped._pipe.state
        mine = np.concatenate([st.x, st.y, st.vx, st.vy])
        ref = run.pipeline.world.read()
        assert np.array_equal(mine, np.concatenate([ref.x, ref.y, ref.vx, ref.vy])), f"diverged at step {steps}"
        steps += 1
        info = info_next
        if term or trunc:
            break
    assert trunc and not term and steps == run.scenario.time.ticks
    assert env._pipe.sensed.levels[agent_row] >= 1
    # The run's switches happened with the agent in the loop (the workload switches graphs).
    assert info["summary"]["status"] == "completed"


def test_one_seed_gives_one_episode_and_another_seed_another():
    env = sgym.LanelessEnv(sgym.EnvConfig(scenario="quick_convoy", overrides=("time.duration_s=4",)))

    def episode(seed):
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        out = [obs["own"].copy()]
        while True:
            obs, r, term, trunc, _ = env.step(env.action_space.sample() * 0.2)
            out.append(np.append(obs["own"], r))
            if term or trunc:
                return np.concatenate(out)

    a, b, c = episode(5), episode(5), episode(6)
    assert np.array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


def test_the_agents_command_is_clipped_at_its_class_limits():
    # mixed_traffic: vehicle classes with limits; the box is the widest class's, the clip the car's own.
    env = sgym.LanelessEnv(sgym.EnvConfig(scenario="mixed_traffic", overrides=("time.duration_s=2",)))
    env.reset(seed=1)
    pipe = env._pipe
    row = int(np.flatnonzero(pipe.ids == env._agent)[0])
    f = pipe.fleet
    assert env.action_space.high[0] == f.max_accel_mps2.max() and env.action_space.low[0] == -f.max_brake_mps2.max()
    env.step(np.array([1e6, -1e6]))  # far past the limits: clipped to the box, then by the saturation code
    assert pipe.ay[row] == f.max_accel_mps2[row] and pipe.ax[row] == -f.max_lateral_accel_mps2[row]


def test_a_contact_of_the_agents_car_ends_the_episode_and_leaves_its_summary(tmp_path):
    out = tmp_path / "agent.rrd"
    env = sgym.LanelessEnv(sgym.EnvConfig(scenario="quick_convoy", overrides=("time.duration_s=30",)),
                           render_mode="rrd", recording=out)
    env.reset(seed=0)
    full = env.action_space.high.copy()
    full[1] = 0.0
    for _ in range(600):  # full throttle into the car ahead
        _, r, term, trunc, info = env.step(full)
        if term or trunc:
            break
    assert term and not trunc and info["contacts"] and r <= -env.config.reward.contact
    assert info["summary"]["status"] == "terminated: contact"
    from sandbox.io.readback import read_recording

    rec = read_recording(out)
    assert rec.complete and rec.t_s.size >= 2 and env._agent in rec.ids.tolist()
    assert rec.t_s[-1] == pytest.approx(info["t_s"])  # the recording ends on the contact's state


def test_rgb_array_draws_the_cars():
    env = sgym.LanelessEnv(sgym.EnvConfig(scenario="quick_convoy", overrides=SHORT), render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert (img == 0).all(axis=2).any()  # the agent's car, in black
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 3  # walls, road and cars of other colours


def test_on_an_open_road_the_agent_is_a_sources_first_car_and_its_trip_ends_at_the_exit():
    env = sgym.LanelessEnv(sgym.EnvConfig(scenario="on_ramp", agent_source=1, overrides=("time.duration_s=80",)))
    obs, info = env.reset(seed=0)
    pipe = env._pipe
    assert env._agent == pipe.open.first_of_source[1] and info["t_s"] > 0  # the traffic ran until it entered
    assert obs["own"][0] > pipe.scn.road.width_m  # it starts on the ramp, beside the road
    while True:
        obs, r, term, trunc, info = env.step(np.array(info["law_command"]))
        if term or trunc:
            break
    assert term and info["summary"]["status"] == "terminated: left by an exit" and not info["contacts"]
    assert r == 0.0  # the step it leaves by: no penalty, and no car left to score
    assert "performance" not in info["summary"]  # wall-clock timings are not part of an episode's info
