"""Ray: the local instance of tests/conftest.py (started once per test process)."""

import os
import pickle
import signal
import socket
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")

from trajtrack import Scenario, simulate  # noqa: E402
from trajtrack.cli import main  # noqa: E402
from trajtrack.controllers import REGISTRY, SimpleController, make_controller  # noqa: E402
from trajtrack.controllers.gpi import Grid  # noqa: E402
from trajtrack import distributed  # noqa: E402
from trajtrack.distributed import Cell, run_cells  # noqa: E402
from trajtrack.errors import ConfigError  # noqa: E402
from trajtrack.experiments import compare, flatten  # noqa: E402
from trajtrack.references import Lissajous  # noqa: E402

TIMING = ("official.avg_iter_ms", "step_time_ms.median", "step_time_ms.p99", "step_time_ms.max", "build_time_s")


@pytest.fixture(scope="module", autouse=True)
def _pickle_this_module_by_value():
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers cannot import tests


def same_runs(a, b):
    """Equal metrics and trajectories, timings aside."""
    assert a.results.keys() == b.results.keys()
    for name in a.results:
        for ra, rb in zip(a.results[name], b.results[name], strict=True):
            fa, fb = flatten(ra.metrics), flatten(rb.metrics)
            for k in TIMING:
                fa.pop(k), fb.pop(k)
            assert fa == fb
            np.testing.assert_array_equal(ra.states, rb.states)


def test_compare_on_ray_equals_serial(local_ray):
    sc = Scenario.default().replace(steps=60)
    names = ["simple", "cec"] if "cec" in REGISTRY else ["simple"]
    serial = compare(sc, names, seeds=3, progress=False)
    remote = compare(sc, names, seeds=3, progress=False, use_ray=True)
    same_runs(serial, remote)

    def untimed(study):
        return {name: ({k: v for k, v in s["metrics"].items() if k not in TIMING}, s["unsafe_runs"], s["solver"])
                for name, s in study.summary().items()}

    assert untimed(serial) == untimed(remote)


def test_gpi_and_the_hybrid_on_ray_equal_serial_with_their_tables_in_the_object_store(local_ray):
    """Ray hands a task the arrays of an object over 100 kB read-only, from its object store:
    a controller that writes into buffers it holds makes its own where it is loaded."""
    sc = Scenario(reference=Lissajous(period=5.0), steps=20)
    grid = Grid(nx=15, ny=15, ntheta=12, nv=3, nomega=5)     # V alone: 10 × 12 × 15 × 15 × 8 B = 216 kB
    options = {name: {"grid": grid, "progress": False} for name in ("gpi", "hybrid")}
    serial = compare(sc, ["gpi", "hybrid"], seeds=2, options=options, progress=False)
    remote = compare(sc, ["gpi", "hybrid"], seeds=2, options=options, progress=False, use_ray=True)
    same_runs(serial, remote)


def _loaded_as_ray_loads(obj):
    """A copy of ``obj`` unpickled as Ray's object store hands it to a task: every array's
    buffer out of band and read-only (pickle protocol 5)."""
    buffers = []
    data = pickle.dumps(obj, protocol=5, buffer_callback=buffers.append)
    return pickle.loads(data, buffers=[memoryview(b.raw()).toreadonly() for b in buffers])


@pytest.mark.parametrize("name, options", [
    ("gpi", {"grid": Grid(nx=7, ny=7, ntheta=8, nv=3, nomega=5), "progress": False}),
    ("hybrid", {"grid": Grid(nx=7, ny=7, ntheta=8, nv=3, nomega=5), "progress": False, "horizon": 4}),
    ("cec", {"horizon": 4}),
    pytest.param("cec", {"horizon": 4, "compiled": True}, marks=pytest.mark.needs_cc)])
def test_a_controller_loaded_read_only_runs_as_the_original(name, options):
    """What a controller writes into in place (GPI's lookahead buffers, CEC's bounds, which
    its guard narrows) is its own, writable and shared by its solvers, where it is loaded."""
    sc = Scenario(reference=Lissajous(period=5.0), steps=20)
    ctrl = make_controller(name, sc, **options)
    clone = _loaded_as_ray_loads(ctrl)
    cec = getattr(clone, "cec", clone)
    if name != "gpi":
        assert all(b.flags.writeable for b in cec._bounds)
        assert all(s._inputs[2] is cec._bounds[0] for s in cec._solvers)     # lbx: shared by the solvers
    a, b = simulate(sc, ctrl, seed=4), simulate(sc, clone, seed=4)
    np.testing.assert_array_equal(a.states, b.states)


class Sleepy(SimpleController):
    """Slow enough to be killed mid-run; writes its worker's PID to ``pid_dir`` on step 5."""

    name = "sleepy"

    def __init__(self, scenario, pid_dir=""):
        super().__init__(scenario)
        self.pid_dir = pid_dir

    def __call__(self, t, state):
        if t == 5 and self.pid_dir and os.getpid() != int(Path(self.pid_dir, "driver").read_text()):
            Path(self.pid_dir, f"{os.getpid()}").write_text("")
        time.sleep(0.005)
        return super().__call__(t, state)


def test_killed_worker_mid_compare_still_gives_complete_equal_results(local_ray, tmp_path, monkeypatch):
    monkeypatch.setitem(REGISTRY, "sleepy", Sleepy)
    (tmp_path / "driver").write_text(str(os.getpid()))
    sc = Scenario.default().replace(steps=80)
    serial = compare(sc, ["sleepy"], seeds=4, progress=False)
    killed = []

    def killer():
        deadline = time.time() + 60
        while time.time() < deadline and not killed:
            for p in tmp_path.iterdir():
                if p.name.isdigit():
                    os.kill(int(p.name), signal.SIGKILL)
                    killed.append(int(p.name))
                    return
            time.sleep(0.01)

    thread = threading.Thread(target=killer)
    thread.start()
    remote = compare(sc, ["sleepy"], seeds=4, options={"sleepy": {"pid_dir": str(tmp_path)}},
                     progress=False, use_ray=True)
    thread.join()
    assert killed, "no worker was killed"
    assert len(remote.results["sleepy"]) == 4
    same_runs(serial, remote)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("address", ["not an address", "localhost:99999", None])
def test_bad_address_exits_2_with_one_line(capsys, address):
    address = address or f"127.0.0.1:{_free_port()}"
    assert main(["compare", "--controllers", "simple", "--seeds", "1", "--ray", "--address", address]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--address" in err


def test_address_without_ray_flag_is_rejected(capsys):
    assert main(["compare", "--address", "127.0.0.1:6379"]) == 2
    assert "needs --ray" in capsys.readouterr().err


def test_sweep_on_ray_equals_serial(local_ray, tmp_path):
    from trajtrack.experiments import sweep

    f = tmp_path / "s.toml"
    f.write_text('controller = "simple"\n[scenario]\nsteps = 40\n'
                 '[[variant]]\nname = "slow"\noptions = { k_v = 0.3 }\n'
                 '[[variant]]\nname = "fast"\noptions = { k_v = 0.9 }\n')
    same_runs(sweep(f, seeds=2, progress=False), sweep(f, seeds=2, progress=False, use_ray=True))


def test_gpi_solve_command_on_ray(local_ray, tmp_path, capsys):
    grid = tmp_path / "g.toml"
    grid.write_text("nx = 7\nny = 7\nntheta = 6\nnv = 2\nnomega = 3\n")
    cfg = tmp_path / "c.toml"
    cfg.write_text("[reference]\nperiod = 5.0\n")          # 10 slices a sweep: each a round of actor calls
    assert main(["gpi", "solve", "--grid", str(grid), "--config", str(cfg), "--ray", "--workers", "2",
                 "--no-cache"]) == 0
    out = capsys.readouterr().out
    assert "converged True" in out and "setup" in out


class SlowBuild(SimpleController):
    """A build that takes 1 s, leaves (its PID, start, end) in ``log_dir`` and warns; with
    ``fail`` it raises a ConfigError instead. Each run leaves its start in ``log_dir/runs``.
    With ``meet`` (a folder) it first waits, up to 60 s, until another build has started
    there too, and writes whether one did into its log."""

    name = "slow_build"

    def __init__(self, scenario, log_dir="", fail=False, meet=""):
        start = time.time()
        met = ""
        if meet:
            Path(meet, str(os.getpid())).write_text("")
            while len(list(Path(meet).iterdir())) < 2 and time.time() < start + 60:
                time.sleep(0.01)
            met = "met" if len(list(Path(meet).iterdir())) >= 2 else "alone"
        time.sleep(1.0)
        if fail:
            raise ConfigError("controller.slow_build.fail", "asked to fail")
        warnings.warn(f"built in process {os.getpid()}")
        super().__init__(scenario)
        self.log_dir = log_dir
        Path(log_dir, f"{os.getpid()}-{start}-{time.time()}").write_text(met)

    def __call__(self, t, state):
        if t == 0:
            Path(self.log_dir, "runs", f"{time.time()}").write_text("")
        return super().__call__(t, state)


def _slow_cells(tmp_path, sc, **options):
    (tmp_path / "runs").mkdir()
    return [Cell(f"c{i}", sc, SlowBuild, {"log_dir": str(tmp_path), **options}, [i, i + 1]) for i in range(2)]


def _builds(tmp_path):
    """(PID, start, end) of each build logged in tmp_path."""
    return [tuple(float(x) for x in p.name.split("-")) for p in tmp_path.iterdir() if p.is_file()]


def test_no_run_on_ray_is_timed_beside_a_build(local_ray, tmp_path):
    with pytest.warns(UserWarning, match="built in process"):
        run_cells(_slow_cells(tmp_path, Scenario.default().replace(steps=30)), use_ray=True, progress=False)
    starts = [float(p.name) for p in (tmp_path / "runs").iterdir()]
    assert len(starts) == 4
    assert not any(start < t < end for _, start, end in _builds(tmp_path) for t in starts)


def test_cells_on_ray_build_side_by_side_warn_here_and_equal_serial(local_ray, tmp_path, monkeypatch):
    # builds of one CPU each, as a cluster's nodes would run builds of BUILD_CPUS side by side
    monkeypatch.setattr(distributed, "BUILD_CPUS", 1)
    sc = Scenario.default().replace(steps=30)
    (tmp_path / "meet").mkdir()
    cells = _slow_cells(tmp_path, sc, meet=str(tmp_path / "meet"))
    finished = []
    with pytest.warns(UserWarning, match="built in process") as caught:
        remote = run_cells(cells, use_ray=True, progress=False, on_cell=lambda i, runs: finished.append(i))
    builds = _builds(tmp_path)
    assert len(builds) == 2 and builds[0][0] != builds[1][0] and os.getpid() not in {b[0] for b in builds}
    assert [p.read_text() for p in tmp_path.iterdir() if p.is_file()] == ["met", "met"], \
        "a build ran alone: the builds did not run side by side"
    cells = [c._replace(options={"log_dir": c.options["log_dir"]}) for c in cells]     # no one to meet in-process
    assert {int(str(w.message).split()[-1]) for w in caught} == {int(b[0]) for b in builds}
    assert sorted(finished) == [0, 1]
    with pytest.warns(UserWarning, match=f"built in process {os.getpid()}"):
        serial = run_cells(cells, progress=False)
    for a, b in zip(remote, serial, strict=True):
        assert [r.seed for r in a] == [r.seed for r in b]
        for ra, rb in zip(a, b, strict=True):
            np.testing.assert_array_equal(ra.states, rb.states)


def test_a_build_that_fails_on_ray_raises_its_config_error(local_ray, tmp_path):
    sc = Scenario.default().replace(steps=10)
    (tmp_path / "runs").mkdir()
    cells = [Cell("ok", sc, SlowBuild, {"log_dir": str(tmp_path)}, [0]),
             Cell("bad", sc, SlowBuild, {"log_dir": str(tmp_path), "fail": True}, [0, 1])]
    finished = []
    with pytest.raises(ConfigError) as err, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run_cells(cells, use_ray=True, progress=False, on_cell=lambda i, runs: finished.append(i))
    assert type(err.value) is ConfigError and str(err.value) == "controller.slow_build.fail: asked to fail"
    assert 1 not in finished


def test_bench_on_ray_equals_serial(local_ray, tmp_path):
    from trajtrack.bench import run_bench

    maps = [("a", Scenario.default().replace(steps=20)), ("b", Scenario.default().replace(steps=20, robot_radius=0.3))]
    serial = run_bench(maps, ["simple"], [1000, 1001], tmp_path / "serial", progress=False)
    remote = run_bench(maps, ["simple"], [1000, 1001], tmp_path / "ray", ray=True, progress=False)
    untimed = [{k: v for k, v in m.to_dict().items() if "time" not in k and "ms" not in k} for m in serial.maps]
    assert untimed == [{k: v for k, v in m.to_dict().items() if "time" not in k and "ms" not in k}
                       for m in remote.maps]
    assert sorted(p.name for p in (tmp_path / "serial" / "runs").iterdir()) == \
        sorted(p.name for p in (tmp_path / "ray" / "runs").iterdir())
