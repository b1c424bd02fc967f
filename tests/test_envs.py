import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import trajtrack.envs  # noqa: F401  (registers the environment)
from trajtrack import Scenario, simulate
from trajtrack.controllers import SimpleController
from trajtrack.envs import ENV_ID, TrackingEnv
from trajtrack.dynamics import to_error
from trajtrack.envs import make
from trajtrack.problem import stage_cost


def test_passes_gymnasium_checker():
    check_env(gym.make(ENV_ID).unwrapped, skip_render_check=True)


def test_registered_and_spaces():
    env = gym.make(ENV_ID)
    sc = Scenario.default()
    np.testing.assert_array_equal(env.action_space.low, sc.u_min)
    np.testing.assert_array_equal(env.action_space.high, sc.u_max)
    obs, info = env.reset(seed=0)
    assert obs.shape == (4,) and info["t"] == 0
    np.testing.assert_allclose(obs[:3], np.array(sc.x0) - sc.ref(0))
    assert obs[3] == 0.0


def drive(env, ctrl, seed):
    obs, info = env.reset(seed=seed)
    states, rewards = [info["state"]], []
    while True:
        obs, reward, terminated, truncated, info = env.step(ctrl(info["t"], info["state"]))
        states.append(info["state"])
        rewards.append(reward)
        if terminated or truncated:
            return np.array(states), np.array(rewards), terminated, truncated


def test_controller_through_env_equals_simulate():
    sc = Scenario.default().replace(obstacles=())
    ctrl = SimpleController(sc)
    states, rewards, terminated, truncated = drive(make(sc), ctrl, seed=3)
    ref = simulate(sc, ctrl, seed=3)
    assert truncated and not terminated and len(states) == sc.steps + 1
    np.testing.assert_array_equal(states, ref.states)
    costs = stage_cost(to_error(ref.states[:-1], sc.ref(np.arange(sc.steps))), ref.controls, sc.weights)
    np.testing.assert_allclose(-rewards, costs, atol=1e-12)


def test_terminates_on_collision():
    sc = Scenario.default()
    states, _, terminated, truncated = drive(make(sc), SimpleController(sc), seed=0)
    assert terminated and not truncated
    assert len(states) < sc.steps + 1


@pytest.mark.parametrize("seed", [0, 5])
def test_seeded_reset_is_reproducible(seed):
    env = make()
    a = drive(env, lambda t, x: np.array([0.3, 0.1]), seed)[0]
    b = drive(env, lambda t, x: np.array([0.3, 0.1]), seed)[0]
    np.testing.assert_array_equal(a, b)


def test_render_rgb_array():
    env = TrackingEnv(render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([0.5, 0.0]))
    img = env.render()
    assert img.ndim == 3 and img.shape[2] == 3 and img.shape[0] > 100
    assert img.std() > 0


def test_cec_through_env_equals_simulate():
    from trajtrack.controllers import CEC

    sc = Scenario.default().replace(steps=60)
    ctrl = CEC(sc)
    ctrl.reset()
    states, rewards, terminated, truncated = drive(make(sc), ctrl, seed=4)
    ref = simulate(sc, ctrl, seed=4)  # simulate resets the controller first
    assert truncated and not terminated
    np.testing.assert_allclose(states, ref.states, atol=1e-12)
    np.testing.assert_allclose(-rewards.sum(), ref.metrics["mean_stage_cost"] * sc.steps, rtol=1e-9)


def test_episodes_are_limited_by_the_scenario_steps():
    assert gym.spec(ENV_ID).max_episode_steps is None  # the env truncates at its own scenario's steps
    sc = Scenario.default().replace(steps=7, obstacles=())
    states, _, terminated, truncated = drive(make(sc), lambda t, x: np.zeros(2), seed=0)
    assert truncated and not terminated and len(states) == 8
