"""Pinned metrics: fixed controllers, options and seeds give these metrics.json values.

A restructuring must leave every number here unchanged; a change of default that moves
them updates this pin in its own commit, saying why.
"""

import dataclasses
import json

import pytest

from trajtrack import Scenario, simulate
from trajtrack.cli import main
from trajtrack.controllers import make_controller
from trajtrack.controllers.gpi import Grid

KEYS = ("official.error_trans", "official.error_rot", "aligned.error_trans", "aligned.error_rot",
        "cost", "mean_stage_cost", "collisions", "out_of_bounds", "clipped_controls")
SMALL_GRID = {"nx": 11, "ny": 11, "ntheta": 16, "nv": 3, "nomega": 5}

PINS = [
    ("simple", {}, "default", 0,
     {"official.error_trans": 280.249803272222, "official.error_rot": 45.24905434702924,
      "aligned.error_trans": 312.68062703837757, "aligned.error_rot": 84.02253215068227,
      "cost": 99.4682682218604, "mean_stage_cost": 10.099979346376632, "collisions": 7,
      "out_of_bounds": 44, "clipped_controls": 0}, {"ok": 240}),
    # the fixed-margin CEC of before issue #9, its options then named: the noise-aware defaults
    # (risk tube, reaction nose, midpoint rows, max_iter 15, the guard) move these numbers
    ("cec", {"risk": None, "nose": 0.03, "midpoint": False, "max_iter": 50, "guard": 0.0}, "default", 1,
     {"official.error_trans": 66.80403867888243, "official.error_rot": 66.24605691544252,
      "aligned.error_trans": 20.00601690749359, "aligned.error_rot": 35.7767756486784,
      "cost": 6.030746792243491, "mean_stage_cost": 0.17307416181797108, "collisions": 0,
      "out_of_bounds": 0, "clipped_controls": 1},
     {"ok": 240, "retried": 0, "capped": 0, "guarded": 0, "restarted": 0, "fallback_plan": 0, "fallback_safe": 0}),
    ("cec", {"horizon": 5, "solver": "ipopt", "margin": 0.15, "risk": None, "nose": 0.03, "midpoint": False,
             "max_iter": 50, "guard": 0.0}, "squared_h", 2,
     {"official.error_trans": 66.41063002119569, "official.error_rot": 69.62773986800508,
      "aligned.error_trans": 22.14831167409198, "aligned.error_rot": 41.42342899409479,
      "cost": 4.940971340488838, "mean_stage_cost": 0.15741289965937097, "collisions": 0,
      "out_of_bounds": 0, "clipped_controls": 9},
     {"ok": 240, "retried": 0, "capped": 0, "guarded": 0, "restarted": 0, "fallback_plan": 0, "fallback_safe": 0}),
    ("gpi", {}, "default", 3,
     {"official.error_trans": 75.3186086576192, "official.error_rot": 63.15246171516472,
      "aligned.error_trans": 33.951821284113265, "aligned.error_rot": 33.15594225076531,
      "cost": 7.850593748541891, "mean_stage_cost": 0.28972560045859314, "collisions": 0,
      "out_of_bounds": 0, "clipped_controls": 0}, {"ok": 240, "over_risk": 0}),
    ("gpi", {"grid": SMALL_GRID, "transitions": "gaussian", "lookup": "nearest"}, "default", 4,
     {"official.error_trans": 118.34262070548992, "official.error_rot": 58.92026243647054,
      "aligned.error_trans": 142.13614813765423, "aligned.error_rot": 65.59817442995643,
      "cost": 27.905987290514254, "mean_stage_cost": 2.6265432802390705, "collisions": 1,
      "out_of_bounds": 1, "clipped_controls": 0}, {"ok": 240, "over_risk": 0}),
]


def _scenario(name: str) -> Scenario:
    sc = Scenario.default()
    if name == "squared_h":
        return sc.replace(weights=dataclasses.replace(sc.weights, heading_cost="(1-cos)^2"))
    return sc


def _get(metrics: dict, key: str):
    for part in key.split("."):
        metrics = metrics[part]
    return metrics


def _check(metrics: dict, expected: dict, solver: dict) -> None:
    for key, value in expected.items():
        got = _get(metrics, key)
        if isinstance(value, int):
            assert got == value, key
        else:
            assert got == pytest.approx(value, rel=1e-6, abs=1e-9), key
    assert metrics["solver"] == solver
    assert metrics["steps"] == 240


@pytest.mark.parametrize("name, options, scenario, seed, expected, solver", PINS,
                         ids=[f"{p[0]}-{p[3]}" for p in PINS])
def test_pinned_metrics(name, options, scenario, seed, expected, solver):
    options = dict(options)
    if "grid" in options:
        options["grid"] = Grid(**options["grid"])
    if name == "gpi":
        options["progress"] = False
    sc = _scenario(scenario)
    result = simulate(sc, make_controller(name, sc, **options), seed=seed)
    assert result.metrics["controller"] == name and result.metrics["seed"] == seed
    _check(result.metrics, expected, solver)


def test_pinned_metrics_json_from_cli(tmp_path):
    name, _, _, seed, expected, solver = PINS[0]
    assert main(["run", "--controller", name, "--seed", str(seed), "--out", str(tmp_path)]) == 0
    _check(json.loads((tmp_path / "metrics.json").read_text()), expected, solver)
