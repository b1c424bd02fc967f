"""Ray Tune, on the local Ray instance of tests/conftest.py."""

import math
import signal

import pytest

pytest.importorskip("ray")

from trajtrack import ConfigError, Scenario, Weights  # noqa: E402
from trajtrack.cli import main  # noqa: E402
from trajtrack.controllers import SimpleController  # noqa: E402
from trajtrack.experiments import load_config  # noqa: E402
from trajtrack.simulate import simulate  # noqa: E402
from trajtrack.tuning import (REJECTED, WEIGHT_SPACE, evaluate, score, trial_options, tune_controller,  # noqa: E402
                              tuning_space)


def test_score_rejects_any_collision():
    sc = Scenario.default().replace(steps=60)
    runs = [simulate(sc, SimpleController(sc), seed=s) for s in range(2)]
    assert any(r.metrics["collisions"] for r in runs)
    s, value, unsafe = score(runs, "aligned.error_trans")
    assert s == REJECTED and unsafe > 0
    assert value == pytest.approx(sum(r.metrics["aligned"]["error_trans"] for r in runs) / 2)
    safe = [simulate(sc.replace(obstacles=(), steps=20), SimpleController(sc), seed=0)]
    assert score(safe, "aligned.error_trans")[0] == safe[0].metrics["aligned"]["error_trans"]


def test_trial_options_map_to_weights():
    sc = Scenario.default()
    config = {"Qx": 1.0, "Qy": 2.0, "q": 0.5, "Rv": 0.1, "Rw": 0.2, "horizon": 7.0, "value_weight": 2}
    opts = trial_options(config, sc, tuning_space("hybrid"))
    assert opts["weights"] == Weights(Q=(1.0, 2.0), q=0.5, R=(0.1, 0.2), gamma=sc.weights.gamma)
    assert opts["horizon"] == 7 and isinstance(opts["horizon"], int)
    assert opts["value_weight"] == 2.0 and isinstance(opts["value_weight"], float)
    assert set(opts) == {"weights", "horizon", "value_weight"}


def test_the_search_is_what_the_controller_declares():
    assert set(tuning_space("cec")) == set(WEIGHT_SPACE) | {"horizon"}   # margin: no effect under the risk tube
    assert set(tuning_space("gpi")) == set(WEIGHT_SPACE)
    assert tuning_space("hybrid")["value_weight"] == ("loguniform", 0.3, 3.0)
    with pytest.raises(ConfigError, match="--controller: 'simple' declares no tuning space"):
        tuning_space("simple")


def test_bad_tune_arguments():
    sc = Scenario.default()
    with pytest.raises(ConfigError, match="--controller"):
        tune_controller(sc, "simple")
    with pytest.raises(ConfigError, match="--metric"):
        tune_controller(sc, "cec", metric="speed")
    with pytest.raises(ConfigError, match="seeds 0–99 only"):      # held-out seeds stay held out
        tune_controller(sc, "cec", seeds=101)
    with pytest.raises(ConfigError, match="--samples"):
        tune_controller(sc, "cec", samples=0)


def test_tune_cec_writes_a_config_that_run_accepts(local_ray, tmp_path, capsys):
    sc = Scenario.default().replace(steps=40)
    cfg = tmp_path / "short.toml"
    cfg.write_text("steps = 40\n")
    out = tmp_path / "best.toml"
    code = main(["tune", "--controller", "cec", "--samples", "3", "--seeds", "1", "--config", str(cfg),
                 "--held-out", "2", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    rows = {line.split(" aligned")[0].strip(): line for line in printed.splitlines() if "aligned.error_trans =" in line}
    assert set(rows) == {"best", "defaults", "best, held-out", "defaults, held-out"}, printed
    assert "seeds 0-0" in rows["defaults"] and "seeds 1000-1001" in rows["best, held-out"]
    # the baseline row is the defaults on the same seed
    _, default_value, _ = evaluate(sc, "cec", {}, "aligned.error_trans", 1)
    assert float(rows["defaults"].split("= ")[1].split()[0]) == pytest.approx(default_value, abs=1e-3)
    assert out.read_text().startswith("# trajtrack tune --controller cec") and "# defaults, held-out" in out.read_text()
    scenario, options = load_config(out)
    assert scenario == sc
    best = options["cec"]
    assert isinstance(best["weights"], Weights) and 5 <= best["horizon"] <= 20
    # the reported best is what the written options give when run again
    s, value, unsafe = evaluate(scenario, "cec", best, "aligned.error_trans", 1)
    assert unsafe == 0 and math.isfinite(s)
    reported = float(printed.split("aligned.error_trans = ")[1].split()[0])
    assert value == pytest.approx(reported, abs=1e-3)
    assert main(["run", "--controller", "cec", "--config", str(out), "--out", str(tmp_path / "run")]) == 0


def test_tune_hybrid_searches_its_horizon_and_value_weight(local_ray):
    from trajtrack.controllers.gpi import Grid
    from trajtrack.references import Lissajous

    sc = Scenario(reference=Lissajous(period=5.0), steps=8)
    small = {"grid": Grid(nx=7, ny=7, ntheta=8, nv=3, nomega=5, lookahead_nv=3, lookahead_nomega=5)}
    before = signal.getsignal(signal.SIGINT)
    result = tune_controller(sc, "hybrid", samples=2, seeds=1, options=small, progress=False)
    assert signal.getsignal(signal.SIGINT) is before    # Tune's handler is not left behind
    best = result.best_options
    assert 3 <= best["horizon"] <= 10 and 0.3 <= best["value_weight"] <= 3.0
    assert isinstance(best["weights"], Weights) and len(result.trials) == 2
    s, value, _ = evaluate(sc, "hybrid", {**small, "cache": False, "progress": False, **best},
                           "aligned.error_trans", 1)
    assert value == pytest.approx(result.best_value, abs=1e-6)


def test_the_result_says_when_the_defaults_do_as_well():
    from trajtrack.tuning import Scored, TuneResult

    worse = TuneResult("cec", "aligned.error_trans", {}, 25.0, [], Scored((0, 2), 25.0, 0), Scored((0, 2), 22.5, 0))
    assert "the defaults do at least as well" in worse.lines()[-1]
    better = TuneResult("cec", "aligned.error_trans", {}, 20.0, [], Scored((0, 2), 20.0, 0), Scored((0, 2), 22.5, 0))
    assert not any("defaults do" in line for line in better.lines()) and len(better.lines()) == 2
