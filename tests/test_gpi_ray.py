"""GPI on Ray actors: equal to the in-process kernel, shares its cache entry, survives a
killed actor, on the local Ray instance of tests/conftest.py."""

import os
import signal
import threading
import time

import numpy as np
import pytest

ray = pytest.importorskip("ray")

from trajtrack import ConfigError, Scenario  # noqa: E402
from trajtrack.controllers import GPI  # noqa: E402
from trajtrack.controllers.gpi import Grid, distributed, solve_policy  # noqa: E402
from trajtrack.references import Lissajous  # noqa: E402

SMALL = Grid(nx=5, ny=6, ntheta=6, nv=2, nomega=3, lookahead_nv=3, lookahead_nomega=5)


def assert_same(a, b):
    np.testing.assert_array_equal(a.policy, b.policy)
    np.testing.assert_allclose(a.V, b.V, rtol=0, atol=1e-9)


@pytest.mark.parametrize("workers", [1, 4])             # 4: uneven shards of 2, 2, 1, 1 θ̃ nodes
def test_ray_equals_the_local_kernel(local_ray, short, workers):
    kw = dict(grid=SMALL, transitions="interp", tol=1e-6, cache=False, progress=False)
    local = solve_policy(short, **kw)
    remote = solve_policy(short, backend="ray", workers=workers, **kw)
    assert_same(local, remote)
    assert remote.stats["sweeps"] == local.stats["sweeps"] and remote.key == local.key
    for a, b in zip(local.stats["residuals"], remote.stats["residuals"], strict=True):
        assert a["kind"] == b["kind"] and a["changed"] == b["changed"]
        assert a["residual"] == pytest.approx(b["residual"], rel=1e-9, abs=1e-12)


def test_a_ray_solve_is_reused_by_a_local_run(local_ray, short):
    remote = GPI(short, grid=SMALL, backend="ray", workers=2, progress=False)
    assert remote.solution.stats["cache"] == "miss"
    local = GPI(short, grid=SMALL, progress=False)
    assert local.solution.stats["cache"] == "hit"
    assert_same(local.solution, solve_policy(short, grid=SMALL, cache=False, progress=False))


@pytest.mark.parametrize("workers", [0, -1, 1.5, True, "2"])
def test_bad_workers_name_the_option(short, workers):
    with pytest.raises(ConfigError) as err:
        solve_policy(short, grid=SMALL, backend="ray", workers=workers, cache=False)
    assert err.value.field == "workers"


def test_killed_actor_mid_solve_still_gives_the_serial_result(local_ray, monkeypatch):
    sc = Scenario(reference=Lissajous(period=25.0))      # 50 slices per sweep: a solve of seconds on Ray
    kw = dict(grid=Grid(nx=7, ny=7, ntheta=8, nv=2, nomega=3), tol=1e-9, cache=False, progress=False)
    serial = solve_policy(sc, **kw)
    made = []

    class Spy(distributed.RayKernel):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            made.append(self)

    monkeypatch.setattr(distributed, "RayKernel", Spy)
    killed = {}

    def killer():
        deadline = time.time() + 60
        while not made and time.time() < deadline:
            time.sleep(0.01)
        pid = made[0].pids()[1]
        time.sleep(0.5)                                  # into the sweeps
        os.kill(pid, signal.SIGKILL)
        killed.update(pid=pid, at=time.perf_counter())

    thread = threading.Thread(target=killer)
    thread.start()
    remote = solve_policy(sc, backend="ray", workers=2, **kw)
    done = time.perf_counter()
    thread.join()
    assert killed and killed["at"] < done, "the solve ended before the kill"
    assert killed["pid"] not in made[0].pids()          # the actor was restarted
    assert_same(serial, remote)
