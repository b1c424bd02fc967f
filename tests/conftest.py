"""Fixtures shared by the test modules."""

import pytest

from trajtrack import Scenario
from trajtrack.references import Lissajous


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


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray instance with 2 CPUs, started once per module that asks for it."""
    ray = pytest.importorskip("ray")
    from trajtrack.distributed import connect

    connect(num_cpus=2)
    yield ray
    ray.shutdown()
