"""The Python API and the Gymnasium environment check their arguments like the TOML layer:
a bad argument is a ConfigError naming it, a controller's output is two real numbers (a
NaN one is a counted, warned stop), an action is two real finite numbers, and an episode
lasts its scenario's steps."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from trajtrack import ConfigError, Scenario, Weights, simulate
from trajtrack.controllers import (CEC, GPI, Controller, FunctionController, Hybrid, SimpleController, as_controller,
                                   make_controller)
from trajtrack.controllers.registry import check_name, check_options
from trajtrack.dynamics import step as euler_step
from trajtrack.envs import ENV_ID, TrackingEnv, make
from trajtrack.report import summary_lines
from trajtrack.simulate import noise_sequence
from trajtrack.study import summarize

SC = Scenario.default()
OPEN = SC.replace(obstacles=())
FUZZ = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def raises_naming(field):
    """pytest.raises of a ConfigError whose field is ``field``."""
    return pytest.raises(ConfigError, match=f"^{field}: ")


# -- episodes last the scenario's steps (gym.make and trajtrack.envs.make alike) ----------

def _episode_length(env):
    env.reset(seed=0)
    for k in range(1, 10_000):
        _, _, terminated, truncated, _ = env.step(np.zeros(2))
        if terminated or truncated:
            return k, terminated, truncated


@pytest.mark.parametrize("steps", [10, 500])
@pytest.mark.parametrize("maker", [lambda sc: gym.make(ENV_ID, scenario=sc, noise=False),
                                   lambda sc: make(sc, noise=False)], ids=["gym.make", "envs.make"])
def test_episode_is_truncated_at_the_scenario_steps(maker, steps):
    assert _episode_length(maker(OPEN.replace(steps=steps))) == (steps, False, True)


def test_a_time_limit_given_to_gym_make_cuts_shorter_and_an_ended_episode_refuses_a_step():
    env = gym.make(ENV_ID, scenario=OPEN.replace(steps=10), noise=False, max_episode_steps=4)
    assert _episode_length(env) == (4, False, True)
    env = TrackingEnv(OPEN.replace(steps=3), noise=False)
    assert _episode_length(env) == (3, False, True)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))
    env.reset()
    env.step(np.zeros(2))  # a new episode steps again


# -- every argument of the API checked, the field named ------------------------------------

class Plain(Controller):
    name = "plain"

    def __call__(self, t, state):
        return np.zeros(2)


@pytest.mark.parametrize("call, field", [
    ('simulate(None, ctrl)', 'scenario'),
    ('simulate({"dt": 0.5}, ctrl)', 'scenario'),
    ('simulate(SC, 5)', 'controller'),
    ('simulate(SC, ctrl, noise="yes")', 'noise'),
    ('simulate(SC, ctrl, noise=1)', 'noise'),
    ('simulate(SC, ctrl, progress="no")', 'progress'),
    ('simulate(SC, ctrl, seed=-1)', 'seed'),
    ('simulate(SC, ctrl, seed=1.5)', 'seed'),
    ('simulate(SC, ctrl, seed=True)', 'seed'),
    ('simulate(SC, ctrl, seed=2**64)', 'seed'),
    ('simulate(SC, ctrl, steps=0)', 'steps'),
    ('simulate(SC, ctrl, steps=10**12)', 'steps'),
    ('simulate(SC, ctrl, steps="5")', 'steps'),
    ('noise_sequence(None, 0, 5)', 'scenario'),
    ('noise_sequence(SC, -3, 5)', 'seed'),
    ('noise_sequence(SC, 0, 10**12)', 'steps'),
    ('SimpleController(None)', 'scenario'),
    ('SimpleController("default")', 'scenario'),
    ('Plain(SC, weights={"Q": [1, 1, 1]})', 'weights'),
    ('FunctionController(SC, 5)', 'fn'),
    ('as_controller("simple", SC)', 'controller'),
    ('make_controller("nope", SC)', 'controller'),
    ('make_controller("simple", None)', 'scenario'),
    ('make_controller("cec", {"dt": 0.5})', 'scenario'),
    ('CEC(None)', 'scenario'),
    ('CEC({"dt": 0.5}, horizon=3)', 'scenario'),
    ('GPI(None)', 'scenario'),
    ('Hybrid(None)', 'scenario'),
    ('Hybrid("default", weights={"q": 1.0})', 'scenario'),
    ('check_name(["simple"])', 'controller'),
    ('check_options("simple", "k_v=1")', 'options'),
    ('TrackingEnv(scenario=5)', 'scenario'),
    ('TrackingEnv(noise="yes")', 'noise'),
    ('TrackingEnv(render_mode="human")', 'render_mode'),
    ('make(SC, noise=None)', 'noise'),
    ('TrackingEnv().reset(seed=-1)', 'seed'),
    ('TrackingEnv().reset(seed=0.5)', 'seed'),
    ('TrackingEnv().reset(options=5)', 'options'),
])
def test_a_bad_argument_is_a_config_error_naming_it(call, field):  # each call is its test id
    with raises_naming(field):
        eval(call, {**globals(), "ctrl": SimpleController(SC)})


def test_a_controller_takes_its_own_weights():
    assert Plain(SC, weights=Weights(gamma=0.9)).weights.gamma == 0.9
    assert Plain(SC).weights == SC.weights


@pytest.mark.parametrize("t, state, field", [
    (0, [1, 2], "state"), (0, None, "state"), (0, np.array(1.0), "state"), (0, np.zeros((3, 1)), "state"),
    (0, [1.0, np.nan, 0.0], r"state\[1\]"), (0, [1.0, 2.0, "x"], r"state\[2\]"), (0, [True, 0, 0], r"state\[0\]"),
    (-1, [1.0, 0.0, 0.0], "t"), (0.5, [1.0, 0.0, 0.0], "t"), (None, [1.0, 0.0, 0.0], "t"),
])
def test_simple_controller_checks_its_call(t, state, field):
    with raises_naming(field):
        SimpleController(SC)(t, state)


def test_simple_controller_takes_what_the_loop_gives():
    ctrl = SimpleController(SC)
    u = ctrl(np.int64(3), np.array(SC.x0))
    np.testing.assert_array_equal(u, ctrl(3, list(SC.x0)))
    assert u.shape == (2,)


# -- a controller's output: two real numbers; a NaN one is a counted, warned stop -----------

@pytest.mark.parametrize("out", [(1.0, 2.0, 3.0), None, "ab", (True, 0.0), np.array([True, False]), (1j, 0.0),
                                 np.array([0.1, 0.2], dtype=object), [[0.1, 0.2]], 0.5, {"v": 1, "w": 0}])
def test_a_misshapen_controller_output_is_refused_at_its_first_step(out):
    calls = []

    def fn(t, x):
        calls.append(t)
        return out

    with raises_naming("controller output at step 0"):
        simulate(SC.replace(steps=5), fn)
    assert calls == [0]


def test_the_error_names_the_step_the_bad_output_came():
    with raises_naming("controller output at step 3"):
        simulate(SC.replace(steps=6), lambda t, x: (0.1, 0.0) if t < 3 else None)


OLD_KEYS = {"controller", "seed", "noise", "steps", "official", "aligned", "cost", "mean_stage_cost", "collisions",
            "out_of_bounds", "path_collisions", "min_clearance", "step_time_ms", "build_time_s", "compiled",
            "clipped_controls", "solver", "controller_weights"}


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_output_stops_the_robot_is_counted_and_warned_once(bad):
    sc = OPEN.replace(steps=8)
    nan_steps = {2, 3, 6}
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        r = simulate(sc, lambda t, x: (bad, 0.3) if t in nan_steps else (0.4, 0.2), noise=False)
    assert set(r.metrics) == OLD_KEYS | {"non_finite_controls", "design", "compile_time_s"}
    assert r.metrics["non_finite_controls"] == 3
    assert r.metrics["clipped_controls"] == 3
    assert r.non_finite.tolist() == [t in nan_steps for t in range(8)]
    ours = [w for w in seen if issubclass(w.category, RuntimeWarning)]
    assert len(ours) == 1 and "non-finite control at 3 of 8 steps (first at step 2)" in str(ours[0].message)
    for t in range(8):
        expected = np.zeros(2) if t in nan_steps else np.array([0.4, 0.2])
        np.testing.assert_array_equal(r.controls[t], expected)
        np.testing.assert_allclose(r.states[t + 1], euler_step(r.states[t], expected, sc.dt), atol=1e-15)


def test_non_finite_controls_reach_the_summary_and_the_run_table():
    sc = OPEN.replace(steps=6)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        runs = [simulate(sc, lambda t, x, k=k: (np.nan, 0.0) if t < k else (0.3, 0.0), seed=k) for k in (1, 3)]
    stats = summarize(runs)["metrics"]["non_finite_controls"]
    assert (stats["mean"], stats["min"], stats["max"]) == (2.0, 1.0, 3.0)
    assert "non-finite controls 3" in "\n".join(summary_lines(runs[1].metrics))


def test_a_clean_run_counts_no_non_finite_control_and_warns_nothing():
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        r = simulate(SC.replace(steps=10), SimpleController(SC))
    assert r.metrics["non_finite_controls"] == 0 and not r.non_finite.any()


def test_every_run_warns_again():
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        for _ in range(2):
            simulate(SC.replace(steps=2), lambda t, x: (np.nan, 0.0), noise=False)
    assert sum(issubclass(w.category, RuntimeWarning) for w in seen) == 2


GOOD_OUT = st.one_of(
    st.tuples(st.floats(-5, 5), st.floats(-5, 5)),
    st.lists(st.integers(-5, 5), min_size=2, max_size=2),
    hnp.arrays(st.sampled_from([np.float64, np.float32, np.int64, np.int8, np.uint16]), (2,),
               elements=st.integers(0, 3)),
)
NAN_OUT = st.tuples(st.sampled_from([np.nan, np.inf, -np.inf]), st.floats(-5, 5)).map(
    lambda p: list(p) if p[1] > 0 else np.array(p[::-1]))
BAD_OUT = st.one_of(
    st.none(), st.booleans(), st.floats(), st.text(max_size=4), st.complex_numbers(),
    st.lists(st.floats(-5, 5), max_size=5).filter(lambda v: len(v) != 2),
    st.tuples(st.booleans(), st.floats(-5, 5)), st.tuples(st.floats(-5, 5), st.text(max_size=2)),
    st.tuples(st.complex_numbers(allow_nan=False).filter(lambda z: z.imag != 0), st.floats(-5, 5)),
    st.lists(st.lists(st.floats(-5, 5), min_size=2, max_size=2), min_size=1, max_size=2),
    st.just([10**400, 0]), st.dictionaries(st.text(max_size=2), st.floats(), max_size=2),
    hnp.arrays(st.sampled_from([np.bool_, np.complex128, np.float64, np.object_]),
               hnp.array_shapes(min_dims=0, max_dims=2, max_side=3)).filter(
        lambda a: a.shape != (2,) or a.dtype.kind in "bcO"),
)


@FUZZ
@given(outputs=st.lists(st.one_of(GOOD_OUT.map(lambda v: ("good", v)), NAN_OUT.map(lambda v: ("nan", v)),
                                  BAD_OUT.map(lambda v: ("bad", v))), min_size=1, max_size=5))
def test_any_controller_output_completes_counted_or_is_one_clear_error(outputs):
    kinds = [k for k, _ in outputs]
    sc = SC.replace(steps=len(outputs))
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        if "bad" in kinds:
            with raises_naming(f"controller output at step {kinds.index('bad')}"):
                simulate(sc, lambda t, x: outputs[t][1], noise=False)
            return
        r = simulate(sc, lambda t, x: outputs[t][1], noise=False)
    assert r.metrics["non_finite_controls"] == kinds.count("nan")
    assert sum(issubclass(w.category, RuntimeWarning) for w in seen) == (1 if "nan" in kinds else 0)
    assert np.all(np.isfinite(r.states))


# -- a Gymnasium action: two real finite numbers; one outside U is clipped ------------------

@pytest.mark.parametrize("action", [
    np.array([1 + 1j, 0]), 0.5 + 0j, "ab", "0.5", b"ab", True, np.array([True, False]), [True, 0.2], [0.3, False],
    np.array([0.1, 0.2], dtype=object), [0.1, 0.2, 0.3], [[0.1, 0.2]], np.zeros((2, 1)), 0.5, np.array(0.5), None,
    [np.nan, 0.0], (0.1, np.inf), np.array([-np.inf, 0.0]), {"v": 0.1}, [10**400, 0],
])
def test_an_action_that_is_not_two_real_finite_numbers_is_refused_and_changes_nothing(action):
    env = gym.make(ENV_ID, scenario=OPEN)
    env.reset(seed=0)
    before = env.unwrapped.state.copy()
    with raises_naming("action"):
        env.step(action)
    assert env.unwrapped.t == 0
    np.testing.assert_array_equal(env.unwrapped.state, before)
    env.step(np.array([0.1, 0.0]))  # still usable
    assert env.unwrapped.t == 1


@pytest.mark.parametrize("action", [[1, 0], (0.5, -0.25), np.array([1, 0], dtype=np.int8),
                                    np.array([0.5, 0.25], dtype=np.float32), [np.float64(0.3), np.int32(0)]])
def test_real_numeric_actions_are_taken(action):
    env = TrackingEnv(OPEN, noise=False)
    env.reset(seed=0)
    x0 = env.state.copy()
    env.step(action)
    np.testing.assert_allclose(env.state, euler_step(x0, np.asarray(action, dtype=float), SC.dt), atol=1e-15)


def test_an_action_outside_u_is_clipped_into_it():
    env = TrackingEnv(OPEN, noise=False)
    _, info = env.reset(seed=0)
    x0 = info["state"]
    _, reward, _, _, info = env.step([5.0, -5.0])
    inside = np.array([SC.v_max, SC.omega_min])
    np.testing.assert_allclose(info["state"], euler_step(x0, inside, SC.dt), atol=1e-15)
    other = TrackingEnv(OPEN, noise=False)
    other.reset(seed=0)
    assert other.step(inside)[1] == reward


REAL_ACTION = st.one_of(
    st.tuples(st.floats(-3, 3), st.floats(-3, 3)),
    st.lists(st.integers(-3, 3), min_size=2, max_size=2),
    hnp.arrays(st.sampled_from([np.float64, np.float32, np.int16, np.uint8]), (2,), elements=st.integers(0, 3)),
)


@FUZZ
@given(action=st.one_of(REAL_ACTION.map(lambda a: (True, a)), BAD_OUT.map(lambda a: (False, a)),
                        NAN_OUT.map(lambda a: (False, a))))
def test_any_action_is_taken_clipped_or_refused_naming_action(action):
    ok, value = action
    env = TrackingEnv(OPEN, noise=False)
    env.reset(seed=0)
    x0 = env.state.copy()
    if not ok:
        with raises_naming("action"):
            env.step(value)
        np.testing.assert_array_equal(env.state, x0)
        return
    env.step(value)
    u = np.clip(np.asarray(value, dtype=float), SC.u_min, SC.u_max)
    np.testing.assert_allclose(env.state, euler_step(x0, u, SC.dt), atol=1e-15)
