"""The scenario family: deterministic, well-posed, within its ranges, and its command."""

import json
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from PIL import Image

from trajtrack import ConfigError, Scenario
from trajtrack.bound import lower_bound
from trajtrack.cli import main
from trajtrack.problem import start_is_clear, start_margin, unsafe_positions
from trajtrack.scenarios import SPEED_SAMPLES, Draw, Family, draw, random_scenario, rejection
from trajtrack.shapes import Box, Disc

FAMILY = Family()
SEEDS = range(20)
HARD = Family(obstacles=(6, 6), radius=(1.0, 1.4), robot_radius=(0.3, 0.3), near_share=1.0, box_share=0.0)


@pytest.fixture(scope="module")
def draws() -> list[Draw]:
    return [draw(seed) for seed in SEEDS]


def test_same_seed_same_map_other_seeds_other_maps(draws):
    assert random_scenario(3) == draws[3].scenario
    assert len({d.scenario.to_toml() for d in draws}) == len(draws)


def test_every_map_is_well_posed(draws):
    for d in draws:
        sc, m = d.scenario, FAMILY.check_margin
        assert m >= 3 * max(sc.sigma[:2])          # the start and the path keep 3 σ of one step's noise
        assert not unsafe_positions(sc, np.asarray(sc.x0[:2]), m) and start_is_clear(sc, m)
        assert lower_bound(sc, m, 0.05).feasible
        w = d.witness
        assert w.feasible and not w.relaxed and w.margin >= m and w.clearance >= 0
        assert w.per_step <= FAMILY.most_error
        np.testing.assert_allclose(sc.x0, sc.reference_table[0])


def test_every_parameter_within_the_family(draws):
    f = FAMILY
    kinds = set()
    for d in draws:
        sc, ref = d.scenario, d.scenario.reference
        kinds.add(ref.kind)
        assert ref.kind in f.kinds and sc.plant in f.plants and sc.dt == f.dt and sc.steps == f.steps
        assert f.period[0] <= ref.period <= f.period[1] and (ref.period / f.dt).is_integer()
        sizes = {"circle": ("radius",), "lissajous": ("A", "B"), "figure_eight": ("A", "B")}.get(ref.kind)
        values = [getattr(ref, k) for k in sizes] if sizes else np.hypot(*np.array(ref.points).T)
        assert all(f.size[0] <= v <= f.size[1] for v in values)
        if ref.kind == "lissajous":
            assert ref.ratio in f.ratios
        speed = np.linalg.norm(ref.velocity(np.arange(SPEED_SAMPLES) / SPEED_SAMPLES * ref.period), axis=1)
        assert speed.max() <= f.speed_share * sc.v_max * (1 + 1e-9)
        assert f.robot_radius[0] <= sc.robot_radius <= f.robot_radius[1]
        assert f.obstacles[0] <= len(sc.obstacles) <= f.obstacles[1]
        for ob in sc.obstacles:
            rho = ob.radius if isinstance(ob, Disc) else min(ob.size) / 2
            assert f.radius[0] <= rho <= f.radius[1]
            if isinstance(ob, Box):
                assert f.box_aspect[0] <= max(ob.size) / min(ob.size) <= f.box_aspect[1] + 1e-9
        near = sum(float(np.min(ob.distance(sc.reference_table[:, :2]))) <= f.near + 1e-9 for ob in sc.obstacles)
        assert near >= math.ceil(f.near_share * len(sc.obstacles))
    assert kinds == set(f.kinds)


def _turn_steps(heading: float, toward: float, rates: tuple[float, float], dt: float) -> float:
    """Steps of a full-rate turn, one way or the other, until the heading is a right angle
    or more from the direction ``toward`` (rad): by stepping the turn."""
    best = math.inf
    for rate in (rates[1], rates[0]):                   # left at ω_max, right at ω_min
        if rate == 0:
            continue
        h, k = heading, 0
        while abs(math.remainder(toward - h, 2 * math.pi)) < math.pi / 2 - 1e-12 and k < 100:
            h, k = h + rate * dt, k + 1
        best = min(best, k)
    return best


@settings(max_examples=200, deadline=None)
@given(heading=st.floats(-math.pi, math.pi), bearing=st.floats(-math.pi, math.pi),
       rates=st.sampled_from([(-1.0, 1.0), (-0.3, 1.0), (0.0, 1.0), (-1.0, 0.0)]), dt=st.sampled_from([0.1, 0.5]))
def test_start_margin_grows_with_the_steps_turned_in_place(heading, bearing, rates, dt):
    """margin·√(k + 1) with k the steps a turn in place takes (stepped here) before the heading
    is a right angle from the disc's direction; the margin alone where the robot can reverse."""
    alpha = abs(math.remainder(bearing - heading, 2 * math.pi))
    assume(abs(alpha - math.pi / 2) > 1e-5)                 # no heading on a boundary of the count
    for turn in (math.pi / 2 - alpha, math.pi / 2 + alpha):
        for rate in rates:
            assume(rate == 0 or abs(turn / (abs(rate) * dt) - round(turn / (abs(rate) * dt))) > 1e-5)
    disc = Disc((math.cos(bearing), math.sin(bearing)), 0.3)
    got = start_margin(disc, (0.0, 0.0, heading), 0.1, 0.12, dt, 0.0, rates)
    assert got == pytest.approx(0.12 * math.sqrt(_turn_steps(heading, bearing, rates, dt) + 1), rel=1e-6)
    assert start_margin(disc, (0.0, 0.0, heading), 0.1, 0.12, dt, -0.5, rates) == 0.12


def test_a_start_facing_a_disc_is_rejected_where_one_behind_is_kept():
    """A disc 0.2 m ahead of the start (more than the 0.12 m margin, less than the √5·0.12 m
    that four steps of turning in place need) makes the map's start unclear; behind, it does not."""
    base = random_scenario(0, obstacles=(0, 0))
    x, y, th = base.x0
    for ahead, clear in ((1.0, False), (-1.0, True)):
        c = (x + ahead * (0.5 + base.robot_radius) * math.cos(th), y + ahead * (0.5 + base.robot_radius) * math.sin(th))
        sc = base.replace(obstacles=(Disc(c, 0.3),))
        assert start_is_clear(sc, 0.12) is clear
        assert (rejection(sc, FAMILY)[0] == "start") is not clear


def test_boxes_are_drawn():
    sc = random_scenario(1, box_share=1.0)
    assert all(isinstance(o, Box) for o in sc.obstacles)
    assert all(isinstance(o, Disc) for o in random_scenario(1, box_share=0.0).obstacles)


def test_a_hard_family_rejects_and_counts():
    d = draw(0, HARD)
    assert d.rejected > 0 and len(d.reasons) == d.rejected
    assert set(d.reasons) <= {"start", "reference", "speed", "path", "segment", "far"}
    with pytest.raises(ConfigError) as exc:
        draw(0, HARD.replace(tries=d.rejected))
    assert exc.value.field == "tries" and "rejected" in exc.value.problem


def test_toml_round_trip(draws, tmp_path):
    for d in draws[:8]:
        path = tmp_path / "map.toml"
        path.write_text(d.scenario.to_toml())
        assert Scenario.from_toml(path) == d.scenario


def test_overrides(tmp_path):
    assert len(random_scenario(2, obstacles=(2, 2)).obstacles) == 2
    assert random_scenario(2, kinds=("circle",)).reference.kind == "circle"
    path = tmp_path / "family.toml"
    path.write_text('kinds = ["figure_eight"]\nplants = ["exact"]\n')
    family = Family.from_toml(path)
    assert family == Family(kinds=("figure_eight",), plants=("exact",))
    sc = random_scenario(2, family)
    assert sc.reference.kind == "figure_eight" and sc.plant == "exact"


@pytest.mark.parametrize("changes, field", [
    ({"nope": 1}, "nope"), ({"radius": (0.6, 0.2)}, "radius"), ({"radius": (0.2,)}, "radius"),
    ({"kinds": ("spiral",)}, "kinds[0]"), ({"kinds": ()}, "kinds"), ({"kinds": ("circle", "circle")}, "kinds"),
    ({"ratios": (0,)}, "ratios[0]"), ({"period": (30.2, 30.4)}, "period"), ({"size": (1.0, 3.0)}, "size"),
    ({"obstacles": (2, 1.5)}, "obstacles[1]"), ({"near_share": 1.5}, "near_share"), ({"tries": 0}, "tries"),
    ({"plants": ("warp",)}, "plants[0]"), ({"check_cell": 0.0}, "check_cell"), ({"robot_radius": (0.0, 1.6)},
                                                                               "robot_radius"),
])
def test_bad_overrides_name_their_field(changes, field):
    with pytest.raises(ConfigError) as exc:
        random_scenario(0, **changes)
    assert exc.value.field == field


@pytest.mark.parametrize("call, field", [(lambda: draw(-1), "seed"), (lambda: draw(1.5), "seed"),
                                         (lambda: draw(0, "family"), "family")])
def test_bad_arguments_name_their_field(call, field):
    with pytest.raises(ConfigError) as exc:
        call()
    assert exc.value.field == field


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_scenario_random_command_writes_the_map_and_its_picture(tmp_path, capsys):
    out = tmp_path / "maps" / "map.toml"
    code, stdout, err = _run(capsys, "scenario", "random", "--seed", "4", "--out", str(out))
    assert code == 0, err
    assert Scenario.from_toml(out) == random_scenario(4)
    assert f"rejected draws: {draw(4).rejected}" in stdout
    with Image.open(out.with_suffix(".png")) as im:
        assert im.size[0] > 300 and im.size[1] > 300


def test_bound_command(tmp_path, capsys):
    cfg = tmp_path / "map.toml"
    cfg.write_text(random_scenario(4).to_toml())
    code, stdout, err = _run(capsys, "bound", "--config", str(cfg), "--margin", "0.1", "--cell", "0.05")
    assert code == 0, err
    value = lower_bound(Scenario.from_toml(cfg), 0.1, 0.05).per_step
    assert stdout.startswith(f"bound: {value:.4f} m a step") and len(stdout.splitlines()) == 1
    code, stdout, err = _run(capsys, "bound", "--config", str(cfg), "--cell", "0.05", "--json")
    assert code == 0 and json.loads(stdout)["cell"] == 0.05


@pytest.mark.parametrize("argv, field", [
    (("bound", "--margin", "-1"), "--margin"), (("bound", "--cell", "abc"), "--cell"),
    (("bound", "--cell", "1e-5"), "--cell"), (("scenario", "random", "--seed", "-1"), "--seed"),
    (("scenario", "random", "--family", "FAMILY"), "radius"),
])
def test_bad_command_lines_end_with_one_line(argv, field, tmp_path, capsys):
    argv = tuple(str(tmp_path / "f.toml") if a == "FAMILY" else a for a in argv)
    (tmp_path / "f.toml").write_text("radius = [0.5, 0.1]\n")
    code, stdout, err = _run(capsys, *argv, *(("--out", str(tmp_path / "m.toml")) if "random" in argv else ()))
    assert code == 2 and len(err.strip().splitlines()) == 1 and field in err
    assert not (tmp_path / "m.toml").exists()
