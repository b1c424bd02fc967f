"""Trusted caches and checked results: a cached artefact (compiled library, GPI solution) is
used only when its record vouches for its bytes and its key, else rebuilt; a GPI value that
is not finite is refused, never cached; memory is estimated before it is allocated, the
lookahead included; a cache that cannot be written is run without; a killed writer's
temporaries are cleaned by the next writer."""

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from trajtrack import ConfigError, Scenario, artefacts, simulate
from trajtrack.cli import main
from trajtrack.controllers import CEC, value_kernel
from trajtrack.controllers.compiled import _source, libraries
from trajtrack.controllers.gpi import GPI, Grid, build_model, gpi, solve_policy
from trajtrack.controllers.gpi import memory as gpi_memory
from trajtrack.controllers.gpi import solve as gpi_solve
from trajtrack.controllers.gpi.windows import axis_weights, window_bound
from trajtrack.controllers.gpi.settings import SolverSettings
from trajtrack.fileio import cache_dir
from trajtrack.references import Lissajous

SMALL = Grid(nx=5, ny=5, ntheta=6, nv=2, nomega=3, lookahead_nv=3, lookahead_nomega=5)
QUICK = {"grid": SMALL, "backend": "numpy", "progress": False}      # no Numba warm-up


@pytest.fixture(scope="module")
def plain():
    """A 10-step lap with no discs: a small NLP, about a second to compile."""
    return Scenario(reference=Lissajous(period=10.0)).replace(obstacles=(), steps=10)


OTHER = {"weights": {"heading_cost": "(1-cos)^2"}}   # another NLP of the same shape (weights are parameters)


def _cec(scenario, **options):
    return CEC(scenario, horizon=3, retry=False, **options)


@pytest.fixture(scope="module")
def built(plain, tmp_path_factory):
    """Two NLPs of one shape (CEC and CEC with the squared heading cost): their C sources and
    their clean libraries with records, compiled once into a folder of their own."""
    sources = [_source(_cec(plain, compiled=False, **kw)._solvers[0].function) for kw in ({}, OTHER)]
    folder = tmp_path_factory.mktemp("clean")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("TRAJTRACK_CACHE_DIR", str(folder))
        paths = libraries(sources)
    assert all(isinstance(p, Path) for p in paths)
    return sources, folder, [p.name for p in paths]


def _seed_cache(built) -> list[Path]:
    """The clean libraries and records copied into this test's cache; their paths there."""
    _, folder, names = built
    cache_dir().mkdir(parents=True, exist_ok=True)
    for p in folder.iterdir():
        shutil.copyfile(p, cache_dir() / p.name)
    return [cache_dir() / name for name in names]


def _swap(a: Path, b: Path) -> None:
    for x, y in ((a, b), (artefacts.record_path(a), artefacts.record_path(b))):
        tmp = x.with_name("swap")
        x.rename(tmp)
        y.rename(x)
        tmp.rename(y)


DAMAGES = {
    "another's bytes": lambda a, b: shutil.copyfile(b, a),
    "another's bytes and record": lambda a, b: [shutil.copyfile(x, y) for x, y in
                                                ((b, a), (artefacts.record_path(b), artefacts.record_path(a)))],
    "truncated to half": lambda a, b: a.write_bytes(a.read_bytes()[: a.stat().st_size // 2]),
    "zero bytes": lambda a, b: a.write_bytes(b""),
    "no record": lambda a, b: artefacts.record_path(a).unlink(),
    "record of garbage": lambda a, b: artefacts.record_path(a).write_bytes(b"[" * 5000),
    "swapped": _swap,
}


# ---------------------------------------------------------------- the records
def test_a_published_file_is_trusted_for_its_key_only(tmp_path):
    path = tmp_path / "thing.bin"
    with artefacts.workspace(tmp_path) as work:
        (work / "thing.bin").write_bytes(b"some bytes")
        artefacts.publish(work / "thing.bin", path, "key-a")
    assert artefacts.trusted(path, "key-a") and not artefacts.trusted(path, "key-b")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["thing.bin", "thing.bin.sha256"]   # workspace gone
    path.write_bytes(b"some bytez")                       # same size, other bytes
    assert not artefacts.trusted(path, "key-a")
    (tmp_path / "dir").mkdir()
    assert not artefacts.trusted(tmp_path / "dir", "key-a") and not artefacts.trusted(tmp_path / "none", "key-a")


def _key_of(path: Path) -> str:
    return json.loads(artefacts.record_path(path).read_text())["key"]


@pytest.mark.needs_cc
@pytest.mark.parametrize("damage", list(DAMAGES))
def test_a_damaged_library_is_rebuilt(built, damage):
    sources, _, _ = built
    a, b = _seed_cache(built)
    (clean_a, key_a), (clean_b, key_b) = [(p.read_bytes(), _key_of(p)) for p in (a, b)]
    assert clean_a != clean_b
    DAMAGES[damage](a, b)
    assert not artefacts.trusted(a, key_a)
    assert libraries(sources) == [a, b]
    assert a.read_bytes() == clean_a and artefacts.trusted(a, key_a)      # built again (compiles are repeatable)
    assert b.read_bytes() == clean_b and artefacts.trusted(b, key_b)
    assert not list(cache_dir().glob(".*"))                               # no temporaries left


@pytest.mark.needs_cc
def test_another_nlps_library_under_this_key_is_not_run(built, plain, monkeypatch):
    """The issue's silent case: another CEC's library renamed to this one's name ran with
    that CEC's results. Now it is rebuilt, and the run is the virtual machine's."""
    monkeypatch.setenv("TRAJTRACK_COMPILE", "1")
    a, b = _seed_cache(built)
    shutil.copyfile(b, a)
    vm, other = _cec(plain, compiled=False), _cec(plain, compiled=False, **OTHER)
    fast = _cec(plain, compiled=True)
    assert fast.compiled and artefacts.trusted(a, _key_of(a))
    ref = simulate(plain, vm, seed=0).states
    assert np.abs(simulate(plain, other, seed=0).states - ref).max() > 1e-6   # the wrong library would show
    np.testing.assert_allclose(simulate(plain, fast, seed=0).states, ref, rtol=0, atol=1e-9)


# ---------------------------------------------------------------- GPI results
def test_gpi_cache_entry_without_its_record_is_solved_again(short):
    kw = QUICK
    first = solve_policy(short, **kw)
    (path,) = cache_dir().glob("gpi-*.npz")
    assert artefacts.trusted(path, first.key)
    artefacts.record_path(path).unlink()
    again = solve_policy(short, **kw)
    assert again.stats["cache"] == "miss" and artefacts.trusted(path, first.key)
    assert solve_policy(short, **kw).stats["cache"] == "hit"


def _overflowing_grid() -> Grid:
    """A grid whose stage costs overflow (past the field's bound, as a grid built around it)."""
    grid = Grid(nx=5, ny=5, ntheta=8)
    object.__setattr__(grid, "extent", 1e300)
    return grid


def test_a_value_that_overflows_is_refused_and_not_cached(short):
    with pytest.raises(ConfigError, match=r"^grid: .*not finite"):
        solve_policy(short, **{**QUICK, "grid": _overflowing_grid()})
    with pytest.raises(ConfigError, match=r"^grid: .*not finite"):
        GPI(short, **{**QUICK, "grid": _overflowing_grid()})
    assert not list(cache_dir().glob("gpi-*"))


def test_gpi_stops_unconverged_when_the_value_overflows(short, monkeypatch):
    """Finite costs whose discounted sum overflows: the sweeps stop at the first non-finite
    residual, not converged, and the solve is refused (the result check, after the sweeps)."""
    model = build_model(short, SMALL)
    huge = dataclasses.replace(model, state_cost=np.full_like(model.state_cost, 1e308))
    with np.errstate(over="ignore", invalid="ignore"):
        V, _, stats = gpi(huge, SolverSettings(grid=SMALL, backend="numpy"), progress=False)
    assert not stats["converged"] and not np.isfinite(stats["residuals"][-1]["residual"])
    assert stats["sweeps"]["improve"] <= 2
    monkeypatch.setattr(gpi_solve, "build_model", lambda *args: huge)
    with pytest.raises(ConfigError, match=r"^grid: the GPI value is not finite"):
        solve_policy(short, **QUICK)
    assert not list(cache_dir().glob("gpi-*"))


# ---------------------------------------------------------------- memory
def test_a_lookahead_too_large_is_refused_before_the_solve(short, monkeypatch, tmp_path, capsys):
    def no_solve(*args, **kwargs):
        raise AssertionError("solved although the lookahead cannot be held")

    monkeypatch.setattr(gpi_solve, "gpi", no_solve)
    huge = dataclasses.replace(SMALL, lookahead_nv=100_000, lookahead_nomega=100_000)
    with pytest.raises(ConfigError, match=r"^grid: this GPI grid needs about"):
        GPI(short, **{**QUICK, "grid": huge})
    cfg = tmp_path / "c.toml"
    cfg.write_text("[controller.gpi]\nbackend = \"numpy\"\ngrid = {nx = 5, ny = 5, ntheta = 6, lookahead_nv = 100000, "
                   "lookahead_nomega = 100000}\n")
    assert main(["run", "--controller", "gpi", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "grid" in err[0] and "GiB" in err[0]
    assert not list(cache_dir().glob("gpi-*"))


def test_the_estimate_holds_a_gpi_solve_and_its_lookahead(short):
    """The estimate bounds the measured peak of a solve, the controller's tables and two
    lookahead steps (NumPy backend: every array is seen by tracemalloc); without the
    lookahead it would not."""
    sc = short.replace(plant="exact")              # a position factor per lookahead control
    grid = dataclasses.replace(SMALL, lookahead_nv=40, lookahead_nomega=60)
    settings = SolverSettings(grid=grid, backend="numpy")
    GPI(sc, grid=SMALL, backend="numpy", cache=False, progress=False)   # the lookahead kernel compiled (once)
    tracemalloc.start()
    try:
        ctrl = GPI(sc, grid=grid, backend="numpy", cache=False, progress=False)
        ctrl(0, sc.x0)
        ctrl(1, sc.x0)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert gpi_memory.memory_estimate(sc, settings) < peak <= gpi_memory.memory_estimate(sc, settings, "gpi")


@pytest.mark.parametrize("scheme", ["interp", "gaussian"])
@pytest.mark.parametrize("spacing, sigma", [("quadratic", 0.05), ("uniform", 0.3), ("quadratic", 0.0)])
def test_window_bounds_and_model_bytes_hold(short, scheme, spacing, sigma):
    grid = Grid(nx=15, ny=9, ntheta=12, nv=3, nomega=4, spacing=spacing, extent=2.0)
    nodes, mu = grid.x_nodes, np.linspace(-3.0, 3.0, 2001)
    assert axis_weights(mu, nodes, sigma, scheme).w.shape[-1] <= window_bound(nodes, sigma, scheme)
    sc = short.replace(sigma=(sigma, sigma, sigma))
    model = build_model(sc, grid, scheme)
    assert model.nbytes <= gpi_memory.model_bytes(sc, grid, scheme) <= 2 * model.nbytes


# ---------------------------------------------------------------- a cache that cannot be written
@pytest.fixture
def blocked(tmp_path, monkeypatch):
    """TRAJTRACK_CACHE_DIR under a regular file: it can be neither made nor written."""
    (tmp_path / "file").write_text("not a folder")
    monkeypatch.setenv("TRAJTRACK_CACHE_DIR", str(tmp_path / "file" / "cache"))
    return tmp_path / "file" / "cache"


def test_gpi_runs_without_a_cache_it_cannot_write(short, blocked):
    with pytest.warns(RuntimeWarning, match="cannot write the cache") as caught:
        a = solve_policy(short, **QUICK)
        b = solve_policy(short, **QUICK)
    assert len([w for w in caught if "cannot write the cache" in str(w.message)]) == 1
    assert a.stats["cache"] == b.stats["cache"] == "miss"
    np.testing.assert_array_equal(a.V, b.V)


def test_a_run_goes_on_without_a_cache_it_cannot_write(tmp_path, blocked, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[reference]\nperiod = 5.0\n[controller.gpi]\nbackend = \"numpy\"\n[controller.gpi.grid]\nnx = 5\nny = 5\nntheta = 6\nnv = 2\nnomega = 3\n")
    with pytest.warns(RuntimeWarning, match="cannot write the cache"):
        assert main(["run", "--controller", "gpi", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 0
    assert (tmp_path / "o").is_dir()


@pytest.mark.skipif(os.geteuid() == 0,
                    reason="a read-only folder is writable by root")
def test_a_read_only_cache_is_read_and_not_written(short, tmp_path, monkeypatch):
    first = solve_policy(short, **QUICK)             # cached while writable
    cache_dir().chmod(0o555)
    try:
        assert solve_policy(short, **QUICK).stats["cache"] == "hit"
        with pytest.warns(RuntimeWarning, match="cannot write the cache"):
            other = solve_policy(short, **QUICK, tol=1e-4)
        assert other.stats["cache"] == "miss" and first.key != other.key
    finally:
        cache_dir().chmod(0o755)


@pytest.mark.needs_cc
def test_compiled_code_without_a_writable_cache(plain, blocked, monkeypatch):
    """CEC compiles into this process's own folder (removed at exit) and runs as the virtual
    machine does; the hybrid's value kernel is built the same way."""
    monkeypatch.setenv("TRAJTRACK_COMPILE", "1")
    with pytest.warns(RuntimeWarning, match="cannot write the cache"):
        fast = _cec(plain, compiled=True)
    assert fast.compiled
    own = artefacts.store(private=True)                    # this process's own folder
    assert list(own.glob("nlp-*.so")) and not blocked.exists()
    np.testing.assert_allclose(simulate(plain, fast, seed=0).states,
                               simulate(plain, _cec(plain, compiled=False), seed=0).states, rtol=0, atol=1e-9)
    (kernel,) = libraries([value_kernel.SOURCE.read_text(encoding="utf-8")], "value-kernel", "the value kernel",
                          value_kernel.KERNEL)
    assert isinstance(kernel, Path) and kernel.parent == own and artefacts.trusted(kernel, _key_of(kernel))


# ---------------------------------------------------------------- temporaries of killed writers
WRITER = """
import os, sys
from pathlib import Path
from trajtrack import artefacts
with artefacts.workspace(Path(sys.argv[1])) as work:
    (work / "nlp-0123.so.c").write_bytes(b"x" * 100_000)
    print(work, flush=True)
    sys.stdin.read()      # until killed
"""


def test_a_killed_writers_temporaries_are_cleaned_by_the_next_writer(tmp_path):
    folder = tmp_path / "cache"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(folder)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    try:
        work = Path(proc.stdout.readline().strip())
        assert work.parent == folder and (work / "nlp-0123.so.c").is_file()
        with artefacts.workspace(folder):
            assert work.is_dir()                       # its writer still runs: kept
        proc.send_signal(signal.SIGKILL)              # no finally runs
        proc.wait()
        assert work.is_dir()
        with artefacts.workspace(folder) as mine:
            assert not work.exists() and mine.is_dir()
        assert not list(folder.iterdir())
    finally:
        proc.kill()
        proc.wait()


def test_the_command_shows_the_cache_warning_on_one_line(tmp_path, blocked):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[reference]\nperiod = 5.0\n[controller.gpi]\nbackend = \"numpy\"\n[controller.gpi.grid]\nnx = 5\nny = 5\nntheta = 6\nnv = 2\nnomega = 3\n")
    proc = subprocess.run([sys.executable, "-c", "import sys; from trajtrack.cli import main; sys.exit(main())",
                           "run", "--controller", "gpi", "--config", str(cfg), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=300, env={**os.environ, "TQDM_DISABLE": "1"})
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if "cache" in ln]
    assert len(lines) == 1 and lines[0].startswith("trajtrack: warning: cannot write the cache "), lines
    assert "RuntimeWarning" not in proc.stderr and "warnings.warn" not in proc.stderr
