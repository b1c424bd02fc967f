"""CEC and the hybrid on compiled code (trajtrack.controllers.compiled): the same runs as
CasADi's virtual machine, built once into the cache, and a safe retreat when no compiler
works."""

import functools
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from trajtrack import ConfigError, Scenario, simulate
from trajtrack.cli import main
from trajtrack.controllers import CEC, Hybrid, value_kernel
from trajtrack.controllers.compiled import GENERATED, KERNEL, c_compiler, compile_wanted, libraries
from trajtrack.fileio import cache_dir
from trajtrack.references import Lissajous



@pytest.fixture
def scenario():
    """A 20-step lap of the default scenario (two discs near the path)."""
    return Scenario(reference=Lissajous(period=10.0))


@pytest.mark.needs_cc
def test_compiled_cec_gives_the_virtual_machine_run_and_is_cached(scenario, monkeypatch):
    vm = CEC(scenario, horizon=4, compiled=False)
    assert not vm.compiled
    fast = CEC(scenario, horizon=4, compiled=True)
    assert fast.compiled
    libs = sorted(cache_dir().glob("nlp-*.so"))
    assert len(libs) == 2                                  # fatrop's and the retry's (ipopt)
    assert not list(cache_dir().glob(".nlp-*"))            # no temporaries left
    for seed in (0, 7):
        a, b = simulate(scenario, vm, seed=seed), simulate(scenario, fast, seed=seed)
        np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-9)
        np.testing.assert_allclose(b.controls, a.controls, rtol=0, atol=1e-9)

    def no_compiler(*args, **kwargs):
        raise AssertionError("compiled again although the library is cached")

    monkeypatch.setattr(subprocess, "Popen", no_compiler)
    again = CEC(scenario, horizon=4, compiled=True)
    assert again.compiled and sorted(cache_dir().glob("nlp-*.so")) == libs
    np.testing.assert_array_equal(simulate(scenario, again, seed=0).states, simulate(scenario, fast, seed=0).states)


@pytest.mark.needs_cc
def test_a_different_nlp_gets_its_own_library(scenario):
    CEC(scenario, horizon=3, compiled=True, retry=False)
    CEC(scenario, horizon=3, compiled=True, retry=False, terminal_weight=2.0, weights={"q": 9.0})
    assert len(list(cache_dir().glob("nlp-*.so"))) == 1     # weights are parameters: the same NLP
    CEC(scenario, horizon=4, compiled=True, retry=False)
    assert len(list(cache_dir().glob("nlp-*.so"))) == 2


@pytest.mark.needs_cc
def test_each_level_reaches_the_compiler_and_has_its_own_library(monkeypatch):
    source = "double trajtrack_level_test(double x) { return 2.0 * x; }\n"
    commands, real = [], subprocess.Popen

    def recorded(args, **kwargs):
        commands.append(list(args))
        return real(args, **kwargs)

    monkeypatch.setattr(subprocess, "Popen", recorded)
    generated, kernel = libraries([source])[0], libraries([source], level=KERNEL)[0]
    assert GENERATED != KERNEL and isinstance(generated, Path) and isinstance(kernel, Path)
    assert generated != kernel and len(commands) == 2
    assert commands[0][1] == GENERATED and commands[1][1] == KERNEL
    assert libraries([source]) == [generated] and len(commands) == 2      # cached: no compile again
    levels = []

    def refused(sources, stem, what, level):
        levels.append(level)
        return [RuntimeError("not built here")]

    monkeypatch.setattr(value_kernel, "libraries", refused)
    with pytest.raises(RuntimeError, match="not built here"):
        value_kernel._library.__wrapped__()                               # the value kernel asks for KERNEL
    assert levels == [KERNEL]


def test_a_broken_compiler_warns_and_keeps_the_virtual_machine(scenario, monkeypatch):
    monkeypatch.setenv("CC", "false")                      # exits 1 without a word
    monkeypatch.setenv("TRAJTRACK_COMPILE", "1")
    with pytest.warns(RuntimeWarning, match="could not compile the NLP"):
        ctrl = CEC(scenario, horizon=3, retry=False)
    assert not ctrl.compiled
    assert not list(cache_dir().glob("*nlp-*"))            # neither a library nor a temporary
    ref = CEC(scenario, horizon=3, retry=False, compiled=False)
    np.testing.assert_array_equal(simulate(scenario, ctrl, seed=1).states, simulate(scenario, ref, seed=1).states)
    with pytest.raises(ConfigError, match="compiled.*could not compile"):
        CEC(scenario, horizon=3, retry=False, compiled=True)


def test_when_auto_compiles(monkeypatch):
    monkeypatch.setenv("TRAJTRACK_COMPILE", "0")
    assert not compile_wanted("auto")
    monkeypatch.setenv("TRAJTRACK_COMPILE", "1")
    assert compile_wanted("auto") == (c_compiler() is not None)
    monkeypatch.setenv("CC", os.path.join(os.sep, "no", "such", "cc"))
    assert c_compiler() is None and not compile_wanted("auto") and not compile_wanted(False)
    with pytest.raises(ConfigError, match="compiled.*no C compiler"):
        compile_wanted(True)


@pytest.mark.needs_cc
def test_compiled_hybrid_gives_the_virtual_machine_run_and_is_cached(scenario, monkeypatch):
    vm = Hybrid(scenario, horizon=2, retry=False, compiled=False, progress=False)
    fast = Hybrid(scenario, horizon=2, retry=False, compiled=True, progress=False)
    assert fast.compiled and not vm.compiled
    assert fast.terminal.kernel is not None and fast.terminal.value is None and vm.terminal.kernel is None and vm.terminal.value is not None
    libs = sorted(cache_dir().glob("nlp-*.so"))
    assert len(libs) == 1 and not list(cache_dir().glob(".*tmp*"))
    kernel = Path(value_kernel._library()[1])     # built once a process (in an earlier test's cache, maybe)
    assert kernel.name.startswith("value-kernel-") and kernel.is_file()

    def no_compiler(*args, **kwargs):
        raise AssertionError("compiled again although the libraries are cached")

    monkeypatch.setattr(subprocess, "Popen", no_compiler)
    again = Hybrid(scenario, horizon=2, retry=False, compiled=True, progress=False)
    assert again.compiled and sorted(cache_dir().glob("nlp-*.so")) == libs
    assert again.terminal.kernel.id != fast.terminal.kernel.id                          # one table each in the kernel
    for ctrl in (fast, again):
        a, b = simulate(scenario, vm, seed=3), simulate(scenario, ctrl, seed=3)
        np.testing.assert_allclose(b.states, a.states, rtol=0, atol=1e-9)


def test_a_hybrid_without_a_working_compiler_warns_and_runs(scenario, monkeypatch):
    monkeypatch.setenv("CC", "false")
    monkeypatch.setenv("TRAJTRACK_COMPILE", "1")
    monkeypatch.setattr(value_kernel, "_library", functools.lru_cache(maxsize=1)(value_kernel._library.__wrapped__))
    with pytest.warns(RuntimeWarning, match="could not compile the value kernel"):
        ctrl = Hybrid(scenario, horizon=2, retry=False, progress=False)
    assert not ctrl.compiled and ctrl.terminal.kernel is None and not list(cache_dir().glob("*value-kernel-*"))
    ref = Hybrid(scenario, horizon=2, retry=False, progress=False, compiled=False)
    np.testing.assert_array_equal(simulate(scenario, ctrl, seed=2).states, simulate(scenario, ref, seed=2).states)
    with pytest.raises(ConfigError, match="compiled.*could not compile the value kernel"):
        Hybrid(scenario, horizon=2, retry=False, progress=False, compiled=True)


def test_bad_compiled_values_name_the_field(scenario, capsys, tmp_path):
    with pytest.raises(ConfigError, match="compiled"):
        CEC(scenario, compiled="yes")
    with pytest.raises(ConfigError, match="compiled"):
        Hybrid(scenario, compiled=1)
    assert main(["run", "--controller", "cec", "--opt", "compiled=sometimes", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "compiled" in err[0]
