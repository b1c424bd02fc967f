"""trajtrack bench: a small suite, its leaderboard against the runs, resuming, the command."""

import json

import casadi
import numpy as np
import pytest

from trajtrack import bench
from trajtrack.bench import BenchMap, run_bench
from trajtrack.leaderboard import bound_figure
from trajtrack.fileio import json_nulls
from trajtrack.cli import main
from trajtrack.config import load_config
from trajtrack.metrics import RunMetrics, is_unsafe
from trajtrack.scenario import Scenario

SEEDS = [1000, 1001, 1002]


def _maps():
    base = Scenario.default().replace(steps=20)          # bounds 0.0045 and 0.033 m a step
    return [("a", base), ("b", base.replace(robot_radius=0.3))]


def _runs(out):
    found = {}
    for path in sorted((out / "runs").glob("*.json")):
        doc = json.loads(path.read_text())
        found[doc["map"], doc["controller"]] = [RunMetrics.from_dict(d) for d in doc["runs"]]
    return found


def _counting(monkeypatch):
    """The names of the cells bench runs, over every call of run_cells."""
    calls = []
    real = bench.run_cells

    def counted(cells, *a, **k):
        calls.extend(c.name for c in cells)
        return real(cells, *a, **k)
    monkeypatch.setattr(bench, "run_cells", counted)
    return calls


def test_leaderboard_numbers_equal_the_runs(tmp_path):
    out = tmp_path / "b"
    board = run_bench(_maps(), ["simple"], SEEDS, out, progress=False)
    runs = _runs(out)
    assert set(runs) == {("a", "simple"), ("b", "simple")}
    pooled = runs["a", "simple"] + runs["b", "simple"]
    e = [r.aligned.error_trans / r.steps for r in pooled]
    bounds = {m: json.loads(next((out / "bounds").glob(f"{m}-*.json")).read_text())["per_step"] for m in "ab"}
    row = board.controllers[0]
    assert row.runs == 6 and row.unsafe_runs == sum(is_unsafe(r) for r in pooled)
    assert row.per_step["estimate"] == pytest.approx(np.mean(e))
    assert row.bound_ratio == pytest.approx(np.mean(e) / np.mean([bounds["a"]] * 3 + [bounds["b"]] * 3))
    assert row.build_time_s == max(r.build_time_s for r in pooled)
    for m in board.maps:
        mine = [r.aligned.error_trans / r.steps for r in runs[m.map, "simple"]]
        assert m.per_step == pytest.approx(np.mean(mine))
        assert m.bound_ratio == pytest.approx(np.mean(mine) / bounds[m.map])
    assert json.loads((out / "leaderboard.json").read_text()) == json_nulls(board.to_dict())
    assert "| simple |" in (out / "leaderboard.md").read_text()
    page = (out / "report.html").read_text()
    assert "Pooled over the maps" in page and "Worst maps" in page and "<img" in page and "<script src=" not in page


def test_the_report_figure_has_a_point_per_map_and_controller_at_one_size(tmp_path):
    board = run_bench(_maps(), ["simple", "cec"], SEEDS, tmp_path / "b", progress=False)
    fig = bound_figure(board)
    ax = fig.axes[0]
    points = {(round(x, 12), round(y, 12), line.get_marker(), line.get_color()) for line in ax.lines
              if line.get_marker() in ("o", "x") for x, y in zip(line.get_xdata(), line.get_ydata())}
    colour = {line.get_label(): line.get_color() for line in ax.lines}
    assert points == {(round(r.bound, 12), round(r.per_step, 12), "x" if r.unsafe_runs else "o", colour[r.controller])
                      for r in board.maps}
    assert {"simple", "cec", "1 × the bound", "1.5 × the bound"} <= set(colour)
    assert ax.get_xscale() == ax.get_yscale() == "log" and tuple(fig.get_size_inches()) == (6.4, 4.8)


def test_resume_runs_nothing_new_and_a_change_runs_again(tmp_path, monkeypatch):
    out = tmp_path / "b"
    calls = _counting(monkeypatch)
    first = run_bench(_maps(), ["simple"], SEEDS, out, progress=False)
    assert len(calls) == 2
    again = run_bench(_maps(), ["simple"], SEEDS, out, progress=False)
    assert len(calls) == 2 and again.controllers == first.controllers and again.maps == first.maps
    run_bench(_maps(), ["simple"], SEEDS[:2], out, progress=False)           # another seed range
    assert len(calls) == 4
    changed = [BenchMap(n, sc, {"simple": {"k_v": 0.5}}) for n, sc in _maps()]
    board = run_bench(changed, ["simple"], SEEDS, out, progress=False)      # another option
    assert len(calls) == 6 and board.maps != first.maps


def test_worst_map_commands_name_files_that_load(tmp_path):
    board = run_bench(_maps(), ["simple"], SEEDS, tmp_path / "b", progress=False)
    assert [w.map for w in board.worst] == [m.map for m in sorted(board.maps, key=lambda m: -m.bound_ratio)]
    for w in board.worst:
        words = w.command.split()
        assert words[:4] == ["trajtrack", "run", "--controller", "simple"] and int(words[-1]) in SEEDS
        scenario, options = load_config(words[words.index("--config") + 1])
        assert scenario == dict(_maps())[w.map] and options == {}


def test_shipped_maps_ignore_their_tables_unless_asked(tmp_path):
    (tmp_path / "m.toml").write_text("steps = 20\n[controller.simple]\nk_v = 0.5\n")
    assert bench.shipped_maps(tmp_path)[0].options == {}
    kept = bench.shipped_maps(tmp_path, file_options=True)[0]
    assert kept.options == {"simple": {"k_v": 0.5}} and kept.config == str(tmp_path / "m.toml")


def test_cli_writes_the_leaderboard(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(bench, "shipped_maps", lambda file_options=False: [BenchMap(n, sc) for n, sc in _maps()])
    out = tmp_path / "cli"
    code = main(["bench", "--controllers", "simple", "--seeds", "2", "--out", str(out)])
    stdout, err = capsys.readouterr()
    assert code == 0, err
    assert "simple: unsafe" in stdout
    board = json.loads((out / "leaderboard.json").read_text())
    assert board["seeds"] == [1000, 1001] and board["controllers"][0]["runs"] == 4
    md = (out / "leaderboard.md").read_text().splitlines()
    assert md[2].startswith("command: `trajtrack bench --controllers simple") and md[3].startswith("machine:")
    versions = md[4].removeprefix("versions: ").removesuffix("  ").split(", ")
    assert md[4].startswith("versions: ") and f"casadi {casadi.__version__}" in versions
    assert f"numpy {np.__version__}" in versions and board["versions"] == ", ".join(versions)


@pytest.mark.parametrize("argv, flag", [
    (["--controllers", "nope"], "--controllers"), (["--controllers", ""], "--controllers"),
    (["--seeds", "0"], "--seeds"), (["--seed-start", "-1"], "--seed-start"), (["--maps", "x"], "--maps"),
    (["--no-shipped"], "--maps"), (["--address", "h:1"], "--address"),
    (["--no-shipped", "--maps", "1", "--file-options"], "--file-options")])
def test_cli_bad_input_names_the_flag(tmp_path, capsys, argv, flag):
    code = main(["bench", "--out", str(tmp_path / "o"), *argv])
    _, err = capsys.readouterr()
    assert code == 2 and flag in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_a_controller_is_lost_where_it_is_over_twice_the_best(tmp_path):
    # two variants of the proportional baseline, one with a tenth of its gains: on each map
    # "× the best" is each one's error over the lesser of the two, and the pooled row counts
    # the maps where that is over LOST
    from trajtrack.leaderboard import LOST, leaderboard

    out = tmp_path / "b"
    fast = run_bench(_maps(), ["simple"], SEEDS, out, progress=False)
    slow = run_bench([BenchMap(n, sc, {"simple": {"k_v": 0.05, "k_omega": 0.1}}) for n, sc in _maps()], ["simple"],
                     SEEDS, tmp_path / "c", progress=False)
    runs_fast, runs_slow = _runs(out), _runs(tmp_path / "c")
    runs = {m: {"fast": runs_fast[m, "simple"], "slow": runs_slow[m, "simple"]} for m in "ab"}
    board = leaderboard(runs, {"a": 0.01, "b": 0.02}, {"a": "a.toml", "b": "b.toml"}, SEEDS, "test")
    error = {(r.map, r.controller): r.per_step for r in board.maps}
    for r in board.maps:
        assert r.to_best == pytest.approx(r.per_step / min(error[r.map, "fast"], error[r.map, "slow"]))
    for row in board.controllers:
        mine = [r for r in board.maps if r.controller == row.controller]
        assert row.lost_maps == sum(r.to_best > LOST for r in mine)
        assert row.worst_to_best == max(r.to_best for r in mine)
    assert min(r.to_best for r in board.maps) == 1.0
    assert fast.maps[0].to_best == 1.0                     # alone, a controller is its own best
