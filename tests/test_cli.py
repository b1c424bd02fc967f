import json
import subprocess
import sys

import pytest
from PIL import Image

from trajtrack.cli import main


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_run_simple_writes_metrics_and_figures(tmp_path, capsys):
    out = tmp_path / "run"
    code, stdout, err = _run(capsys, "run", "--controller", "simple", "--seed", "2", "--out", str(out))
    assert code == 0, err
    assert "official" in stdout and "aligned" in stdout
    m = json.loads((out / "metrics.json").read_text())
    for key in ("controller", "seed", "steps", "official", "aligned", "cost", "mean_stage_cost",
                "collisions", "out_of_bounds", "step_time_ms", "build_time_s"):
        assert key in m
    assert m["controller"] == "simple" and m["seed"] == 2 and m["steps"] == 240
    assert set(m["official"]) == {"error_trans", "error_rot", "avg_iter_ms"}
    assert set(m["step_time_ms"]) == {"median", "p99", "max"}
    for name in ("trajectory.png", "errors.png"):
        with Image.open(out / name) as im:
            assert im.size[0] > 400 and im.size[1] > 300
    assert not (out / "run.gif").exists()


def test_gif_has_a_frame_every_other_step(tmp_path, capsys):
    cfg = tmp_path / "short.toml"
    cfg.write_text("steps = 30\n")
    code, _, err = _run(capsys, "run", "--controller", "simple", "--config", str(cfg), "--gif", "--out", str(tmp_path))
    assert code == 0, err
    with Image.open(tmp_path / "run.gif") as im:
        assert im.n_frames == 16 and im.size == (800, 800)


def test_run_quiet_prints_only_what_it_wrote_and_figures_take_a_format(tmp_path, capsys):
    cfg = tmp_path / "short.toml"
    cfg.write_text("steps = 20\n")
    code, stdout, err = _run(capsys, "run", "--controller", "simple", "--config", str(cfg), "--quiet", "--format", "svg",
                             "--dpi", "72", "--out", str(tmp_path / "o"))
    assert code == 0 and err == "", err
    assert stdout.count("\n") == 1 and stdout.startswith("wrote ") and "trajectory.svg" in stdout
    assert (tmp_path / "o" / "errors.svg").read_text().lstrip().startswith("<?xml")
    code, _, err = _run(capsys, "run", "--format", "gif", "--out", str(tmp_path / "p"))
    assert code == 2 and len(err.strip().splitlines()) == 1 and "--format" in err


def test_no_noise_and_config(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('steps = 30\n[reference]\nkind = "circle"\nradius = 1.5\nperiod = 30.0\n')
    code, _, err = _run(capsys, "run", "--controller", "simple", "--config", str(cfg), "--no-noise", "--out", str(tmp_path / "o"))
    assert code == 0, err
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["steps"] == 30 and m["noise"] is False
    assert m["scenario"]["reference"]["kind"] == "circle"


def test_controller_options_reach_the_controller(tmp_path, capsys):
    code, _, err = _run(capsys, "run", "--controller", "simple", "--opt", "k_v=0.0", "--out", str(tmp_path))
    assert code == 0, err
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["options"] == {"k_v": 0.0}
    assert m["official"]["error_trans"] > 240 * 0.4  # with k_v = 0 the robot never moves


BAD_FILES = {
    "negative sigma": ("sigma = [-0.04, 0.04, 0.004]", "sigma"),
    "zero dt": ("dt = 0", "dt"),
    "v_max < v_min": ("[controls]\nv_max = -0.5", "controls.v_max"),
    "radius <= 0": ("[[obstacles]]\ncenter = [0.0, 0.0]\nradius = -1.0", "obstacles[0].radius"),
    "start in obstacle": ("x0 = [-2.0, -2.0, 0.0]", "x0"),
    "unknown reference": ('[reference]\nkind = "spiral"', "reference.kind"),
    "malformed": ("dt = [1, ", "malformed TOML"),
}


@pytest.mark.parametrize("case", BAD_FILES, ids=list(BAD_FILES))
def test_bad_config_exits_2_with_one_line(tmp_path, capsys, case):
    text, field = BAD_FILES[case]
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text + "\n")
    code, stdout, err = _run(capsys, "run", "--config", str(cfg), "--out", str(tmp_path / "o"))
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and field in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv, needle", [
    (["run", "--config", "/no/such/file.toml"], "no such file"),
    (["run", "--controller", "nope"], "--controller"),
    (["run", "--seed", "x"], "--seed"),
    (["run", "--opt", "gain"], "--opt"),
    (["run", "--opt", "gain=1"], "option gain"),
    (["fly"], "fly"),
])
def test_bad_command_line_exits_2_with_one_line(tmp_path, capsys, argv, needle):
    code, _, err = _run(capsys, *argv, *(["--out", str(tmp_path)] if argv[0] == "run" else []))
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and needle in err


def test_entry_point_has_help_and_no_traceback(tmp_path):
    exe = [sys.executable, "-m", "trajtrack.cli"]
    helped = subprocess.run(exe + ["run", "--help"], capture_output=True, text=True)
    assert helped.returncode == 0
    for flag in ("--controller", "--config", "--seed", "--no-noise", "--out", "--gif"):
        assert flag in helped.stdout
    bad = subprocess.run(exe + ["run", "--config", str(tmp_path / "x.toml")], capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


def test_config_controller_table_sets_defaults_and_opt_overrides(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("steps = 20\n[controller.simple]\nk_v = 0.0\nk_omega = 0.5\n")
    assert main(["run", "--controller", "simple", "--config", str(cfg), "--opt", "k_omega=0.7", "--out", str(tmp_path / "o")]) == 0
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["options"] == {"k_v": 0.0, "k_omega": 0.7}
    cfg.write_text("[controller.warp]\nspeed = 1\n")
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path / "p")]) == 2
    assert "controller.warp" in capsys.readouterr().err


def test_gpi_solve_prints_statistics_and_saves(tmp_path, capsys):
    grid = tmp_path / "g.toml"
    grid.write_text("[grid]\nnx = 7\nny = 7\nntheta = 8\nnv = 2\nnomega = 3\n")
    cfg = tmp_path / "c.toml"
    cfg.write_text('[reference]\nkind = "circle"\nradius = 1.5\nperiod = 10.0\n')
    argv = ["gpi", "solve", "--config", str(cfg), "--grid", str(grid), "--out", str(tmp_path / "sol.npz")]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "cache miss" in out and "converged True" in out and "explicit transition tensor" in out
    assert "nt=20 ntheta=8 nx=7 ny=7" in out
    assert (tmp_path / "sol.npz").stat().st_size > 0
    assert main(argv) == 0
    assert "cache hit" in capsys.readouterr().out
    assert main(argv + ["--no-cache"]) == 0
    assert "cache off" in capsys.readouterr().out
    grid.write_text("[grid]\nnx = 1\n")
    assert main(argv) == 2
    assert "grid.nx" in capsys.readouterr().err


def test_run_hybrid_from_a_controller_table_and_a_bad_value_weight(tmp_path, capsys):
    cfg = tmp_path / "h.toml"
    cfg.write_text("steps = 6\n[reference]\nkind = \"lissajous\"\nperiod = 5.0\n"
                   "[controller.hybrid]\nhorizon = 3\n"
                   "grid = {nx = 7, ny = 7, ntheta = 8, nv = 3, nomega = 5, lookahead_nv = 3, lookahead_nomega = 5}\n"
                   "gpi = {evaluations = 2}\n")
    out = tmp_path / "o"
    code, _, err = _run(capsys, "run", "--controller", "hybrid", "--config", str(cfg), "--no-cache",
                        "--opt", "value_weight=0.5", "--out", str(out))
    assert code == 0, err
    m = json.loads((out / "metrics.json").read_text())
    assert m["controller"] == "hybrid" and m["steps"] == 6
    assert m["options"]["horizon"] == 3 and m["options"]["value_weight"] == 0.5
    assert m["options"]["gpi"] == {"evaluations": 2}
    code, _, err = _run(capsys, "run", "--controller", "hybrid", "--config", str(cfg), "--no-cache",
                        "--opt", "value_weight=-1", "--out", str(tmp_path / "p"))
    assert code == 2 and len(err.strip().splitlines()) == 1 and "value_weight" in err


def test_sweep_with_a_non_string_controller_names_the_field(tmp_path, capsys):
    bad = tmp_path / "s.toml"
    bad.write_text('controller = []\n[[variant]]\nname = "a"\n')      # found by test_config_fuzz
    code, _, err = _run(capsys, "sweep", str(bad), "--out", str(tmp_path / "o"))
    assert code == 2 and len(err.strip().splitlines()) == 1 and "error: controller: " in err


@pytest.mark.parametrize("n, text", [(0, "0.0 B"), (999, "999.0 B"), (1000, "1.0 KB"), (2.5e6, "2.5 MB"),
                                     (7e9, "7.0 GB"), (1e12, "1.0 TB"), (3e15, "3000.0 TB")])
def test_byte_counts_read_in_powers_of_1000(n, text):
    from trajtrack.report import _bytes

    assert _bytes(n) == text
