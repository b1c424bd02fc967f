import json
import math

import numpy as np
import pytest
from PIL import Image

from trajtrack import ConfigError, Scenario
from trajtrack.cli import main
from trajtrack.experiments import SUMMARY_METRICS, compare, load_sweep, summarize, sweep, write_study


def _finite(obj):
    if isinstance(obj, dict):
        return all(_finite(v) for v in obj.values())
    if isinstance(obj, list):
        return all(_finite(v) for v in obj)
    return not isinstance(obj, float) or math.isfinite(obj)


def test_summary_statistics():
    sc = Scenario.default().replace(steps=40)
    study = compare(sc, ["simple"], seeds=3, progress=False)
    runs = study.results["simple"]
    s = summarize(runs)
    x = [r.metrics["aligned"]["error_trans"] for r in runs]
    assert s["runs"] == 3
    a = s["metrics"]["aligned.error_trans"]
    assert {k: a[k] for k in ("mean", "std", "min", "max")} == pytest.approx(
        {"mean": np.mean(x), "std": np.std(x), "min": min(x), "max": max(x)})
    assert a["low"] <= a["mean"] <= a["high"]               # its 95 % bootstrap interval
    unsafe = sum(bool(r.metrics["collisions"] or r.metrics["out_of_bounds"] or r.metrics["path_collisions"])
                 for r in runs)
    assert s["unsafe_runs"] == unsafe
    rate = s["unsafe_rate"]
    assert rate["estimate"] == unsafe / 3 and rate["low"] <= rate["estimate"] <= rate["upper"] <= rate["high"]
    assert set(s["metrics"]) == set(SUMMARY_METRICS)


def test_compare_command_writes_the_report(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "--controllers", "simple", "--seeds", "2", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "| simple |" in printed and "report.md" in printed
    doc = json.loads((out / "results.json").read_text())
    assert doc["seeds"] == [0, 1]
    assert len(doc["runs"]["simple"]) == 2
    assert doc["runs"]["simple"][1]["seed"] == 1
    assert doc["summary"]["simple"]["runs"] == 2
    assert "python" in doc["environment"] and "machine" in doc["environment"]
    assert _finite(doc)
    report = (out / "report.md").read_text()
    for needle in ("| simple |", "![trajectories.png](trajectories.png)", "```toml", "Environment:"):
        assert needle in report
    for name, min_size in (("trajectories.png", (500, 500)), ("errors.png", (600, 400)), ("timing.png", (400, 300))):
        with Image.open(out / name) as im:
            assert im.size[0] >= min_size[0] and im.size[1] >= min_size[1], name
            assert np.asarray(im.convert("L")).std() > 5, name


def test_sweep_file_variants(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('controller = "simple"\nseeds = 2\n[scenario]\nsteps = 30\n'
                 '[[variant]]\nname = "slow"\noptions = { k_v = 0.2 }\n'
                 '[[variant]]\nname = "fast"\noptions = { k_v = 1.0, k_omega = 2.0 }\n')
    scenario, variants, settings = load_sweep(f)
    assert [v.name for v in variants] == ["slow", "fast"] and settings["seeds"] == 2
    assert variants[1].options == {"k_v": 1.0, "k_omega": 2.0}
    study = sweep(f, progress=False)
    assert study.seeds == [0, 1] and study.scenario.steps == 30 and scenario.steps == 30
    a, b = (study.results[n][0].metrics["official"]["error_trans"] for n in ("slow", "fast"))
    assert a != b
    paths = write_study(study, tmp_path / "out")
    assert (tmp_path / "out" / "sweep.png") in paths
    with Image.open(tmp_path / "out" / "sweep.png") as im:
        assert im.size[0] > 600


@pytest.mark.parametrize("text, field", [
    ('controller = "simple"', "variant"),
    ('controller = "nope"\n[[variant]]\nname = "a"', "controller"),
    ('[[variant]]\nname = "a"', "variant[0].controller"),
    ('controller = "simple"\n[[variant]]\nname = "a"\ncolour = 1', "variant[0].colour"),
    ('controller = "simple"\n[[variant]]\nname = "a"\n[[variant]]\nname = "a"', "variant[1].name"),
    ('controller = "simple"\n[[variant]]\nname = "a"\n[variant.weights]\nQx = 1', "variant[0].weights"),
])
def test_bad_sweep_files(tmp_path, text, field):
    f = tmp_path / "bad.toml"
    f.write_text(text + "\n")
    with pytest.raises(ConfigError) as info:
        load_sweep(f)
    assert field in info.value.field


def test_sweep_command_bad_file_exits_2(tmp_path, capsys):
    assert main(["sweep", str(tmp_path / "none.toml")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["compare", "--controllers", "simple,bogus"]) == 2
    assert "--controllers" in capsys.readouterr().err


def test_seed_start_gives_held_out_seeds_and_paired_differences():
    from trajtrack.study import paired_differences

    sc = Scenario.default().replace(steps=30)
    study = compare(sc, ["simple", "cec"], seeds=3, seed_start=1000, progress=False)
    assert [r.seed for r in study.results["cec"]] == [1000, 1001, 1002]
    (pair,) = paired_differences(study.results)
    a = [r.metrics["aligned"]["error_trans"] for r in study.results["simple"]]
    b = [r.metrics["aligned"]["error_trans"] for r in study.results["cec"]]
    d = pair["aligned.error_trans"]
    assert pair["a"] == "simple" and d["difference_estimate"] == pytest.approx(np.mean(np.subtract(a, b)))
    assert d["difference_low"] <= d["difference_estimate"] <= d["difference_high"] and d["n"] == 3
    with pytest.raises(ConfigError, match="--seed-start"):
        compare(sc, ["simple"], seeds=2, seed_start=-1, progress=False)
