"""Fixtures and helpers shared by the test modules."""

import os

import pytest

# before any test module imports ray (Ray 2.61 reads it on import; see cluster.import_ray)
os.environ.setdefault("RAY_AUTH_MODE", "disabled")
# before numba is imported: with a pytest-xdist process per core, each process's share of
# the cores as its Numba threads (parallel kernels across processes would only contend);
# tests/test_gpi.py runs the parallel kernels on two threads in a process of their own
if "PYTEST_XDIST_WORKER_COUNT" in os.environ:
    os.environ.setdefault("NUMBA_NUM_THREADS",
                          str(max(1, (os.cpu_count() or 1) // int(os.environ["PYTEST_XDIST_WORKER_COUNT"]))))

from trajtrack import Scenario
from trajtrack.controllers import CEC
from trajtrack.controllers.compiled import c_compiler
from trajtrack.references import Lissajous


def cec_on_reference(scenario, **options) -> CEC:
    """A CEC that tracks the reference (``route`` False unless given): for tests of its NLP,
    solver chain and margins, which short horizons would otherwise send on a route
    (the route and the rehearsal that picks one: tests/test_route.py)."""
    return CEC(scenario, **{"route": False, **options})


def pytest_runtest_setup(item):
    """A test marked ``needs_cc`` is skipped where no C compiler is found."""
    if item.get_closest_marker("needs_cc") and c_compiler() is None:
        pytest.skip("no C compiler on this machine")


@pytest.fixture(autouse=True)
def _cache_dir(tmp_path, monkeypatch):
    """Every test gets its own cache folder, never ~/.cache/trajtrack, and CEC solves on
    CasADi's virtual machine unless a test asks for compiled code (a compile per NLP would
    take seconds; tests/test_compiled.py checks that both give the same runs)."""
    monkeypatch.setenv("TRAJTRACK_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("TRAJTRACK_COMPILE", "0")


@pytest.fixture(scope="module")
def short():
    """The default scenario with a 5 s (10-step) reference period."""
    return Scenario(reference=Lissajous(period=5.0))


@pytest.fixture(scope="session")
def local_ray(tmp_path_factory):
    """A local Ray instance with 2 CPUs, started once per test process (each xdist worker)
    at the first test that asks for it. Its workers keep the environment of their start,
    before any test's own cache folder: they get a cache folder of their own."""
    ray = pytest.importorskip("ray")
    from trajtrack.distributed import connect

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("TRAJTRACK_COMPILE", "0")      # the workers inherit it: no compiles there either
        mp.setenv("TRAJTRACK_CACHE_DIR", str(tmp_path_factory.mktemp("ray_workers_cache")))
        connect(num_cpus=2)
        yield ray
        ray.shutdown()
