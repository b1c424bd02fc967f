"""Fixtures shared by the test modules."""

import pytest

from trajtrack import Scenario
from trajtrack.references import Lissajous


@pytest.fixture(autouse=True)
def _cache_dir(tmp_path, monkeypatch):
    """Every test gets its own GPI cache folder, never ~/.cache/trajtrack."""
    monkeypatch.setenv("TRAJTRACK_CACHE_DIR", str(tmp_path / "cache"))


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
