"""Bad input is refused up front with exit 2 and one line naming the field; an interrupt
exits 130 and leaves no result presented as whole (issue: hardening)."""

import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from trajtrack import Scenario
from trajtrack.cli import main
from trajtrack.errors import ConfigError
from trajtrack.scenario import Obstacle

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _write(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def _refused(capsys, argv, field: str) -> str:
    """main(argv) exits 2 with exactly one stderr line that names ``field``."""
    t0 = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - t0 < 5.0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("trajtrack: error: ") and field in err[0], err[0]
    assert "Traceback" not in err[0]
    return err[0]


CONFIGS = [  # (file text, controller, field named in the error)
    ("steps = 20\n[reference]\nA = nan\n", "simple", "reference.A"),
    ("steps = 20\n[reference]\nB = inf\n", "simple", "reference.B"),
    ("steps = 20\n[reference]\ndelta = -inf\n", "simple", "reference.delta"),
    ("steps = 20\nsigma = [1e300, 0.04, 0.004]\n", "simple", "sigma"),
    ("steps = 20\n[controller.simple]\nk_v = nan\n", "simple", "k_v"),
    ("steps = 20\n[controller.simple]\nk_v = inf\n", "simple", "k_v"),
    ("steps = 100000000000\n", "simple", "steps"),
    ("[reference]\nperiod = 1e12\n", "simple", "reference.period"),
    ("steps = 20\n[controls]\nv_max = 1e300\n", "cec", "controls.v_max"),
    ("steps = 20\n[reference]\nkind = []\n", "simple", "reference.kind"),
    ("steps = 20\n[[obstacles]]\ncenter = [100.0, 100.0]\nradius = 0.5\n", "simple", "obstacles[0]"),
    ("steps = 20\n[reference]\nkind = \"circle\"\nradius = 3.5\nperiod = 60.0\n", "simple", "reference"),
    ("steps = 20\nobstacles = []\n[workspace]\nx = [1.4, 1.6]\ny = [-0.1, 0.1]\n[reference]\nkind = \"line\"\n"
     "start = [1.45, 0.0]\nend = [1.55, 0.0]\nperiod = 10.0\n", "cec", "margin"),
    ("steps = 20\n[reference]\nkind = \"waypoints\"\npoints = [[2.0, 0.0, 1.0], [0.0, 2.0, 1.0], [-2.0, 0.0, 1.0]]\n",
     "simple", "reference.points"),
    ("steps = 20\n[reference]\nratio = true\n", "simple", "reference.ratio"),
    ("steps = 20\n[controller.cec]\nhorizn = 5\n", "simple", "controller.cec.horizn"),
    ("steps = 20\n[weights]\nQ = [4.0, nan]\n", "simple", "weights.Q"),
]


@pytest.mark.parametrize("text, controller, field", CONFIGS, ids=[c[2] + "-" + str(i) for i, c in enumerate(CONFIGS)])
def test_bad_config_is_refused(tmp_path, capsys, text, controller, field):
    cfg = _write(tmp_path, "bad.toml", text)
    _refused(capsys, ["run", "--controller", controller, "--config", cfg, "--out", str(tmp_path / "o")], field)
    assert not (tmp_path / "o").exists()


OPTS = [  # (--opt pairs, controller, field)
    (["k_v=fast"], "simple", "k_v"),
    (["k_v="], "simple", "k_v"),
    (["k_v=[1,2]"], "simple", "k_v"),
    (["k_v=nan"], "simple", "k_v"),
    (["scenario=1"], "simple", "scenario"),
    (["horizon=1000000"], "cec", "horizon"),
    (["horizon=2.5"], "cec", "horizon"),
    (["grid=\"nope\""], "gpi", "grid"),
]


@pytest.mark.parametrize("opts, controller, field", OPTS, ids=["-".join(o[0]) for o in OPTS])
def test_bad_option_is_refused(tmp_path, capsys, opts, controller, field):
    argv = ["run", "--controller", controller, "--out", str(tmp_path / "o")]
    for o in opts:
        argv += ["--opt", o]
    _refused(capsys, argv, field)
    assert not (tmp_path / "o").exists()


def test_negative_seed_is_refused(tmp_path, capsys):
    _refused(capsys, ["run", "--seed", "-1", "--out", str(tmp_path / "o")], "--seed")
    _refused(capsys, ["compare", "--seeds", "0", "--out", str(tmp_path / "o")], "--seeds")


def test_duplicate_controllers_are_refused(tmp_path, capsys):
    _refused(capsys, ["compare", "--controllers", "simple,simple", "--seeds", "1", "--out", str(tmp_path / "o")],
             "--controllers")


@pytest.mark.parametrize("seeds", ['"many"', "[1, 2]", "2.7", "0", "true"])
def test_bad_sweep_seeds_are_refused(tmp_path, capsys, seeds):
    sweep = _write(tmp_path, "s.toml", f'controller = "simple"\nseeds = {seeds}\n[[variant]]\nname = "a"\n')
    _refused(capsys, ["sweep", sweep, "--out", str(tmp_path / "o")], "seeds")


def test_grid_too_large_for_the_machine_is_refused(tmp_path, capsys):
    grid = _write(tmp_path, "g.toml", "[grid]\nnx = 10000\nny = 10000\n")
    line = _refused(capsys, ["gpi", "solve", "--grid", grid, "--no-cache"], "grid")
    assert "GiB" in line or "GB" in line


@pytest.mark.parametrize("key", ["gridd", "cache", "progress", "lookup"])
def test_gpi_solve_config_options(tmp_path, capsys, key):
    """A typo is refused by name; an online option of the controller is not a solver option."""
    value = {"gridd": '"fine"', "cache": "false", "progress": "false", "lookup": '"nearest"'}[key]
    cfg = _write(tmp_path, "c.toml", f"[reference]\nperiod = 5.0\n[controller.gpi]\n{key} = {value}\n"
                                     "[controller.gpi.grid]\nnx = 5\nny = 5\nntheta = 6\nnv = 2\nnomega = 3\n")
    rc = main(["gpi", "solve", "--config", cfg, "--no-cache"])
    err = capsys.readouterr().err.strip().splitlines()
    if key == "gridd":
        assert rc == 2 and len(err) == 1 and "controller.gpi.gridd" in err[0]
    else:
        assert rc == 0, err


@pytest.mark.parametrize("weights", [{}, None, 3, "heavy"])
def test_scenario_weights_of_the_wrong_type(weights):
    with pytest.raises(ConfigError, match="weights"):
        Scenario(weights=weights)


@pytest.mark.parametrize("field, value", [("x0", "abc"), ("x0", None), ("sigma", None), ("obstacles", 5),
                                          ("obstacles", [3]), ("reference", 3), ("workspace", {}),
                                          ("steps", 2.0), ("dt", "0.5"), ("v_max", None)])
def test_scenario_fields_of_the_wrong_type(field, value):
    with pytest.raises(ConfigError):
        Scenario(**{field: value})


@pytest.mark.parametrize("center, radius", [(None, 1.0), ((0.0,), 1.0), ((0.0, 0.0), "big"), ((0.0, 0.0), math.nan)])
def test_obstacles_of_the_wrong_type(center, radius):
    with pytest.raises(ConfigError, match="obstacle"):
        Obstacle(center, radius)


# ------------------------------------------------------------------ Gymnasium
def test_env_refuses_non_finite_actions_and_steps_after_the_end():
    from trajtrack import envs

    sc = Scenario(x0=(1.5, 0.0, 0.0), obstacles=(Obstacle((2.3, 0.0), 0.5),))   # 0.3 m ahead: one step in
    env = envs.make(sc, noise=False, disable_env_checker=True)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="action"):
        env.step([1.0, 0.0, 3.0])
    assert env.unwrapped.t == 0 and np.allclose(env.unwrapped.state, sc.x0)   # refused: nothing moved
    _, _, terminated, _, _ = env.step(np.array([1.0, 0.0]))
    assert terminated
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0.0, 0.0]))
    env.reset(seed=1)
    _, _, terminated, _, _ = env.step(np.array([0.0, 0.5]))         # a new episode steps again
    assert not terminated


# ------------------------------------------------------------------ Ray addresses
def test_ray_address_of_a_non_ray_service_fails_fast(tmp_path):
    """Something listens there, but it is not Ray: exit 2 quickly, one line, no Ray noise."""
    pytest.importorskip("ray")
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    port = server.getsockname()[1]
    stop = threading.Event()

    def serve():  # an HTTP-ish service: answer anything with a 400 and close
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except OSError:
                continue
            try:
                conn.recv(1024)
                conn.sendall(b"HTTP/1.0 400 Bad Request\r\n\r\n")
            except OSError:
                pass
            conn.close()

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    try:
        proc = _cli(["compare", "--controllers", "simple", "--seeds", "1", "--ray", "--address",
                     f"127.0.0.1:{port}", "--out", str(tmp_path / "o")], timeout=30)
    finally:
        stop.set()
        th.join()
        server.close()
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--address" in lines[0], proc.stderr
    assert not (tmp_path / "o").exists()


def test_unreachable_ray_address_is_one_quiet_line(tmp_path):
    pytest.importorskip("ray")
    with socket.socket() as s:  # a port where nothing listens
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.perf_counter()
    proc = _cli(["compare", "--controllers", "simple", "--seeds", "1", "--ray", "--address",
                 f"127.0.0.1:{port}", "--out", str(tmp_path / "o")], timeout=30)
    assert proc.returncode == 2
    assert time.perf_counter() - t0 < 10.0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--address" in lines[0], proc.stderr


# ------------------------------------------------------------------ interrupts
def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _cli(argv, timeout: float) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "trajtrack.cli", *argv], capture_output=True, text=True,
                          timeout=timeout, env=_env(), stdin=subprocess.DEVNULL)


def _interrupt(argv, after: str, signals: int = 1, timeout: float = 120.0,
               sig: int = signal.SIGINT) -> tuple[int, str]:
    """Start the CLI with its phase markers on (trajtrack.interrupts.phase), wait until its
    stderr shows ``after`` (a marker such as "phase work", or progress text), then send
    ``sig`` ``signals`` times."""
    proc = subprocess.Popen([sys.executable, "-m", "trajtrack.cli", *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env={**_env(), "TRAJTRACK_PHASES": "1"}, stdin=subprocess.DEVNULL)
    seen = b""
    deadline = time.monotonic() + timeout
    os.set_blocking(proc.stderr.fileno(), False)
    while after.encode() not in (seen := seen + (proc.stderr.read() or b"")):
        assert time.monotonic() < deadline and proc.poll() is None, seen.decode(errors="replace")
        time.sleep(0.05)  # polling the pipe; the signal waits for the marker, not for time
    for i in range(signals):
        proc.send_signal(sig)
        time.sleep(0.05)
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail("the interrupted run did not end within 30 s")
    os.set_blocking(proc.stderr.fileno(), True)
    seen += proc.stderr.read()
    return proc.returncode, seen.decode(errors="replace")


# 80 seeds of 60 steps: the signal comes seconds before the work would end
SHORT_RUNS = "steps = 60\n"


@pytest.mark.parametrize("signals", [1, 2])
def test_sigint_during_a_cec_compare_exits_130_and_writes_nothing(tmp_path, tmp_path_factory, signals):
    out = tmp_path / "cmp"
    cfg = _write(tmp_path_factory.mktemp("cfg"), "short.toml", SHORT_RUNS)
    rc, err = _interrupt(["compare", "--controllers", "cec", "--seeds", "80", "--config", cfg, "--out", str(out)],
                         after="cec seed 2", signals=signals)
    assert rc == 130, err
    assert "Traceback" not in err and "interrupted" in err
    assert not out.exists()
    assert not list(tmp_path.iterdir()), list(tmp_path.iterdir())  # no temporary folder left either


def test_sigint_keeps_an_earlier_result_folder_whole(tmp_path, tmp_path_factory):
    out = tmp_path / "cmp"
    cfg = _write(tmp_path_factory.mktemp("cfg"), "short.toml", SHORT_RUNS)
    assert main(["compare", "--controllers", "simple", "--seeds", "2", "--config", cfg, "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    rc, err = _interrupt(["compare", "--controllers", "simple,cec", "--seeds", "80", "--config", cfg,
                          "--out", str(out)], after="cec seed 2")
    assert rc == 130, err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cmp"]


def test_sigint_during_a_run_writes_no_metrics(tmp_path):
    out = tmp_path / "run"
    cfg = _write(tmp_path, "long.toml", "steps = 10000\n")
    rc, err = _interrupt(["run", "--controller", "cec", "--config", cfg, "--out", str(out)], after="phase work")
    assert rc == 130, err
    assert not out.exists()


def test_a_reused_out_folder_is_replaced_as_a_whole(tmp_path):
    out = tmp_path / "cmp"
    out.mkdir()
    (out / "stale.png").write_bytes(b"old")
    assert main(["compare", "--controllers", "simple", "--seeds", "1", "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert "stale.png" not in names and "results.json" in names and "report.md" in names
    doc = json.loads((out / "results.json").read_text())
    assert doc["seeds"] == [0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cmp"]


def test_stale_cache_temporaries_are_cleaned(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("TRAJTRACK_CACHE_DIR", str(cache))
    cache.mkdir()
    stale = cache / ".gpi-0123abcd.npz.deadbeef.tmp"
    stale.write_bytes(b"")
    old = time.time() - 3 * 3600
    os.utime(stale, (old, old))
    fresh = cache / ".gpi-89abcdef.npz.cafe.tmp"     # maybe another process writing now: kept
    fresh.write_bytes(b"")
    cfg = _write(tmp_path, "c.toml", "[reference]\nperiod = 5.0\n[controller.gpi.grid]\n"
                                     "nx = 5\nny = 5\nntheta = 6\nnv = 2\nnomega = 3\n")
    assert main(["gpi", "solve", "--config", cfg]) == 0
    assert not stale.exists() and fresh.exists()


def test_simulate_stops_on_an_interrupt_the_solver_swallowed():
    """CasADi takes a SIGINT inside a solve as a stop request and drops the
    KeyboardInterrupt; the simulator still ends the run."""
    from trajtrack import simulate
    from trajtrack.controllers import CEC
    from trajtrack.interrupts import interrupted

    sc = Scenario(steps=5000)
    ctrl = CEC(sc)
    timer = threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        simulate(sc, ctrl, seed=0)
    timer.join()
    assert interrupted() and time.perf_counter() - t0 < 10.0
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler   # handler restored
    # the interrupt ended that run only: a controller built and run afterwards goes on
    later = Scenario(steps=3)
    assert simulate(later, CEC(later), seed=0).metrics["steps"] == 3


def test_a_signal_where_python_cannot_raise_is_not_printed_and_still_ends_the_block(capsys):
    """A signal caught while a finaliser runs (as an import lock's weakref callback does
    in the CLI's import window) raises nothing there and prints nothing: the flag ends the
    block at the next check. Other unraisable exceptions still reach the hook before."""
    from trajtrack import interrupts

    class Signals:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGINT)

    class Fails:
        def __del__(self):
            raise ValueError("a finaliser's own error")

    seen = []
    hook, sys.unraisablehook = sys.unraisablehook, (mine := lambda u: seen.append(u.exc_type))
    try:
        with interrupts.catching_sigint():
            Fails()
            Signals()
            time.sleep(0.01)
            with pytest.raises(KeyboardInterrupt):
                interrupts.check()
        assert sys.unraisablehook is mine            # the hook before the block is back
        Signals()                                    # outside a block: Python's own handling
    finally:
        sys.unraisablehook = hook
    assert seen == [ValueError, KeyboardInterrupt], seen
    assert capsys.readouterr().err == ""
    assert interrupts.interrupted()


def test_output_folder_replaces_whole_or_not_at_all(tmp_path):
    from trajtrack.fileio import output_folder

    out = tmp_path / "o"
    with output_folder(out) as tmp:
        (tmp / "a.txt").write_text("1")
    assert sorted(p.name for p in out.iterdir()) == ["a.txt"]
    with pytest.raises(RuntimeError):
        with output_folder(out) as tmp:
            (tmp / "b.txt").write_text("2")
            raise RuntimeError("half-way")
    assert sorted(p.name for p in out.iterdir()) == ["a.txt"]           # untouched
    with output_folder(out) as tmp:
        (tmp / "c.txt").write_text("3")
    assert sorted(p.name for p in out.iterdir()) == ["c.txt"]           # replaced as a whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]          # no temporaries left
