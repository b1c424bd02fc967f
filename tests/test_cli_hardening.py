"""The command line checks everything before work starts, and ends on a signal as on Ctrl-C:
outputs (--out) checked and created first, bounds checked before Ray, a Ray --address
probed with Ray's own first call, SIGINT and SIGTERM handled from the first import on
(issue: hardening, round three)."""

import errno
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from test_hardening import _cli, _interrupt, _write
from trajtrack import cluster
from trajtrack.cli import main
from trajtrack.errors import ConfigError

STEPS = "steps = 20\n[reference]\nperiod = 5.0\n"
GRID = "{nx = 5, ny = 5, ntheta = 6, nv = 2, nomega = 3}"


def _one_line(capsys, argv, field: str) -> str:
    """main(argv) exits 2 with one stderr line naming ``field`` and no temporary's name."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("trajtrack: error: ") and field in err[0], err
    assert ".tmp" not in err[0], err[0]
    return err[0]


@pytest.fixture
def no_work(monkeypatch):
    """Any run, study, solve, search or Ray start fails the test: a refusal must come first."""
    def work(*args, **kwargs):
        raise AssertionError("work started before the arguments were checked")

    import trajtrack.controllers.gpi as gpi
    import trajtrack.experiments as experiments
    import trajtrack.study as study
    import trajtrack.tuning as tuning

    for owner, name in ((experiments, "run"), (study.Study, "run"), (gpi, "solve_policy"),
                        (tuning, "tune_controller"), (tuning, "connect"), (cluster, "connect")):
        monkeypatch.setattr(owner, name, work)


# ------------------------------------------------------------------ --out, before any work
OUTS = [  # (argv, what the line says); {tmp} is the test's folder, holding adir/, afile.txt and s.toml
    (["run", "--out", "/"], "root"),
    (["run", "--out", ""], "must name a folder"),
    (["run", "--out", "."], "working folder"),
    (["run", "--out", "{tmp}/afile.txt"], "not a folder"),
    (["run", "--out", "/dev/null"], "not a folder"),
    (["run", "--out", "{tmp}/afile.txt/sub"], "afile.txt"),
    (["compare", "--controllers", "simple", "--seeds", "1", "--out", ""], "must name a folder"),
    (["compare", "--controllers", "simple", "--seeds", "1", "--ray", "--out", "/dev/null"], "not a folder"),
    (["sweep", "{tmp}/s.toml", "--out", "{tmp}/afile.txt"], "not a folder"),
    (["tune", "--out", "{tmp}/adir"], "not a regular file"),
    (["tune", "--out", "/dev/null"], "not a regular file"),
    (["tune", "--out", ""], "must name a file"),
    (["gpi", "solve", "--out", "{tmp}/adir"], "not a regular file"),
    (["gpi", "solve", "--out", "/"], "root"),
]


@pytest.mark.parametrize("argv, says", OUTS, ids=[" ".join(a[:1] + a[-2:]) for a, _ in OUTS])
def test_bad_out_is_refused_before_any_work(tmp_path, capsys, no_work, argv, says):
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile.txt").write_text("x")
    _write(tmp_path, "s.toml", 'controller = "simple"\nseeds = 1\n[[variant]]\nname = "a"\n')
    before = sorted(p.name for p in tmp_path.iterdir())
    line = _one_line(capsys, [a.format(tmp=tmp_path) for a in argv], "--out")
    assert says in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == before       # no temporary left
    assert not list(Path("/").glob("..*.tmp"))


def test_an_unwritable_out_folder_is_refused_naming_the_flag(tmp_path, capsys, no_work, monkeypatch):
    """A read-only mount (as the writers' temporary would meet it): refused first, by name."""
    import trajtrack.fileio as fileio

    def read_only(*args, dir=None, **kwargs):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(Path(dir) / ".o.abcd.tmp"))

    monkeypatch.setattr(fileio.tempfile, "mkstemp", read_only)
    line = _one_line(capsys, ["run", "--out", str(tmp_path / "ro" / "o")], "--out")
    assert "Read-only file system" in line and str(tmp_path / "ro" / "o") in line


def test_out_parent_is_created_first_and_the_run_writes_there(tmp_path, capsys):
    cfg = _write(tmp_path, "c.toml", STEPS)
    out = tmp_path / "new" / "deeper" / "o"
    assert main(["run", "--config", cfg, "--out", str(out)]) == 0
    assert (out / "metrics.json").is_file()


def test_a_write_error_names_the_output_not_its_temporary(tmp_path):
    from trajtrack.fileio import output_folder

    out = tmp_path / "o"
    with pytest.raises(OSError) as info:
        with output_folder(out) as tmp:
            open(tmp / "missing" / "a.txt", "w")
    assert info.value.filename == str(out / "missing" / "a.txt")
    assert sorted(p.name for p in tmp_path.iterdir()) == []


# ------------------------------------------------------------------ bounds, before Ray
@pytest.mark.parametrize("argv, field", [
    (["tune", "--seed", "-1"], "--seed"),
    (["tune", "--samples", "100000000000"], "--samples"),
    (["tune", "--seeds", "101"], "--seeds"),
    (["compare", "--seeds", "5000000", "--ray"], "--seeds"),
    (["compare", "--seeds", "1", "--seed-start", str(2**63)], "--seed-start"),
    (["sweep", "x.toml", "--seeds", "100000000000"], "--seeds"),
    (["run", "--seed", "9" * 400], "--seed"),
    (["gpi", "solve", "--ray", "--workers", "0"], "--workers"),
    (["gpi", "solve", "--ray", "--workers", "100000"], "--workers"),
])
def test_bounds_are_checked_before_ray_starts(capsys, no_work, argv, field):
    t0 = time.perf_counter()
    _one_line(capsys, argv, field)
    assert time.perf_counter() - t0 < 5.0


def test_tune_checks_its_arguments_before_ray(monkeypatch):
    from trajtrack import Scenario
    from trajtrack import tuning
    from trajtrack.tuning import tune_controller

    monkeypatch.setattr(tuning, "connect", lambda *a, **k: pytest.fail("Ray started before the checks"))
    for kwargs, field in (({"seed": -1}, "--seed"), ({"samples": 10**11}, "--samples"),
                          ({"options": {"horizn": 5}}, "horizn")):
        with pytest.raises(ConfigError, match=field):
            tune_controller(Scenario.default(), "cec", **kwargs)


def test_a_bad_sweep_file_is_refused_before_ray(tmp_path, capsys, no_work):
    sweep = _write(tmp_path, "s.toml", 'controller = "simple"\nseeds = 0\n[[variant]]\nname = "a"\n')
    _one_line(capsys, ["sweep", sweep, "--ray", "--out", str(tmp_path / "o")], "seeds")


# ------------------------------------------------------------------ --no-cache
@pytest.mark.parametrize("controller", ["simple", "cec"])
def test_no_cache_is_accepted_by_controllers_without_a_cache(tmp_path, capsys, controller):
    cfg = _write(tmp_path, "c.toml", STEPS)
    assert main(["run", "--controller", controller, "--config", cfg, "--no-cache", "--out", str(tmp_path / "o")]) == 0


def test_no_cache_reaches_a_controller_that_caches(tmp_path, capsys):
    cfg = _write(tmp_path, "c.toml", STEPS)
    cache = Path(os.environ["TRAJTRACK_CACHE_DIR"])
    argv = ["run", "--controller", "gpi", "--config", cfg, "--opt", f"grid={GRID}", "--opt", 'backend="numpy"',
            "--out", str(tmp_path / "o")]
    assert main(argv + ["--no-cache"]) == 0
    assert not list(cache.glob("gpi-*"))
    assert main(argv) == 0
    assert list(cache.glob("gpi-*"))


# ------------------------------------------------------------------ Ray --address
class _H2Server:
    """A local HTTP/2 service that is not Ray: it sends its SETTINGS frame, then either
    stays silent ("silent": the call hangs) or answers every request 404 ("404")."""

    def __init__(self, mode: str) -> None:
        self.mode, self.stop = mode, threading.Event()
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.sock.settimeout(0.2)
        self.address = f"127.0.0.1:{self.sock.getsockname()[1]}"
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        while not self.stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except OSError:
                continue
            with conn:
                try:
                    conn.settimeout(5.0)
                    conn.recv(65536)
                    conn.sendall(b"\x00\x00\x00\x04\x00\x00\x00\x00\x00")               # SETTINGS
                    if self.mode == "404":   # HEADERS, END_STREAM | END_HEADERS, stream 1: :status 404
                        conn.sendall(b"\x00\x00\x01\x01\x05\x00\x00\x00\x01\x8d")
                    while not self.stop.is_set() and conn.recv(65536):
                        pass
                except OSError:
                    pass

    def close(self) -> None:
        self.stop.set()
        self.thread.join()
        self.sock.close()


@pytest.mark.parametrize("mode", ["silent", "404"])
def test_an_http2_service_that_is_not_ray_fails_the_probe(mode):
    server = _H2Server(mode)
    try:
        t0 = time.perf_counter()
        with pytest.raises(ConfigError, match="not a Ray cluster"):
            cluster._check_address(server.address)
        assert time.perf_counter() - t0 < cluster.PROBE_TIMEOUT_S + 1.0
    finally:
        server.close()


def test_an_http2_service_that_is_not_ray_exits_2_in_one_line(tmp_path):
    pytest.importorskip("ray")
    server = _H2Server("silent")
    try:
        t0 = time.perf_counter()
        proc = _cli(["compare", "--controllers", "simple", "--seeds", "1", "--ray", "--address", server.address,
                     "--out", str(tmp_path / "o")], timeout=60)
        elapsed = time.perf_counter() - t0
    finally:
        server.close()
    assert proc.returncode == 2, proc.stderr
    assert elapsed < 10.0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--address" in lines[0] and "not a Ray cluster" in lines[0], proc.stderr
    assert not (tmp_path / "o").exists()


def test_a_real_ray_gcs_passes_the_probe(local_ray, tmp_path, capsys):
    gcs = local_ray.get_runtime_context().gcs_address
    cluster._check_address(gcs, local_ray)
    with pytest.raises(ConfigError, match="not a Ray Client server"):   # a GCS is not a Ray Client server
        cluster._check_address(f"ray://{gcs}", local_ray)
    out = tmp_path / "o"
    assert main(["compare", "--controllers", "simple", "--seeds", "1", "--ray", "--address", gcs,
                 "--out", str(out)]) == 0
    assert (out / "results.json").is_file()


def test_protobuf_fields():
    assert cluster.protobuf_fields(b"\x0a\x00\x12\x03abc") == {1: [b""], 2: [b"abc"]}
    assert cluster.protobuf_fields(b"\x08\x96\x01") == {1: [150]}
    for bad in (b"\x12\x05ab", b"\x0f", b"\x00\x01", b"<html>"):
        assert cluster.protobuf_fields(bad) is None


# ------------------------------------------------------------------ signals
def _only_lines(err: str) -> list[str]:
    """stderr without the phase markers and progress bars."""
    return [line for line in err.strip().splitlines() if not line.startswith("trajtrack: phase")
            and not line.startswith(("tune:", "runs:"))]


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_in_the_import_window_is_one_line(tmp_path, sig, status):
    """The guard is on before the parser's imports: a signal right after it (marker
    "start") ends with one line and the signal's status."""
    out = tmp_path / "o"
    rc, err = _interrupt(["run", "--out", str(out)], after="phase start", sig=sig)
    assert rc == status, err
    assert _only_lines(err) == ["trajtrack: interrupted"], err
    assert not out.exists()


def test_a_signal_that_an_import_turns_into_its_own_error_is_one_line(monkeypatch, capsys):
    """A SIGINT inside a C extension's import can surface as that import's error (numpy's
    ImportError when it lands in PyCapsule_Import): outside the command's own error
    handling, it still ends the command as an interrupt. Another error is left alone."""
    from trajtrack import cli

    def importing(argv):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)                       # the handler raises here
        except KeyboardInterrupt as exc:
            raise ImportError("PyCapsule_Import could not import module \"datetime\"") from exc

    monkeypatch.setattr(cli, "_main", importing)
    assert cli.main([]) == 130
    assert capsys.readouterr().err.strip().splitlines() == ["trajtrack: interrupted"]

    def broken(argv):
        raise ImportError("broken")

    monkeypatch.setattr(cli, "_main", broken)
    with pytest.raises(ImportError, match="broken"):
        cli.main([])


@pytest.mark.parametrize("exit_call, status", [("sys.exit(130)", -signal.SIGINT), ("cli._exit_now(130)", 130)])
def test_an_interrupted_command_keeps_its_status_after_a_native_librarys_ctrl_c(tmp_path, exit_call, status):
    """A KeyboardInterrupt out of Python code that native code ran marks the interpreter,
    whose own exit (run as ``python -m``, as the tests run the command) then ends the process
    by SIGINT whatever the status; the command exits past it, with its status."""
    (tmp_path / "marked.py").write_text("import ctypes, sys\nfrom trajtrack import cli\n"
                                        "ctypes.pythonapi.PyRun_SimpleString(b'raise KeyboardInterrupt')\n"
                                        + exit_call + "\n")
    proc = subprocess.run([sys.executable, "-m", "marked"], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == status, proc.stderr


def test_sigterm_during_a_run_ends_as_sigint_does(tmp_path):
    out = tmp_path / "o"
    cfg = _write(tmp_path, "long.toml", "steps = 10000\n")
    rc, err = _interrupt(["run", "--controller", "cec", "--config", cfg, "--out", str(out)], after="phase work",
                         sig=signal.SIGTERM)
    assert rc == 143, err
    assert _only_lines(err) == ["trajtrack: interrupted"], err
    assert not out.exists()


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_during_tune_trials_is_one_line(tmp_path, sig, status):
    pytest.importorskip("ray")
    cfg = _write(tmp_path, "c.toml", STEPS)
    out = tmp_path / "t.toml"
    rc, err = _interrupt(["tune", "--samples", "2", "--seeds", "1", "--config", cfg, "--out", str(out)],
                         after="phase trial", sig=sig)
    assert rc == status, err
    assert "Traceback" not in err and "KeyError" not in err, err
    assert err.strip().splitlines()[-1] == "trajtrack: interrupted", err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"]


def test_help_does_not_wait_on_the_heavy_imports():
    """`trajtrack --help` loads no solver, Ray or plotting module."""
    proc = subprocess.run([sys.executable, "-c", "import sys; from trajtrack.cli import main\n"
                           "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
                           "print(sorted(m for m in ('ray', 'casadi', 'numba') if m in sys.modules))"],
                          capture_output=True, text=True, timeout=60)
    assert proc.stdout.strip().splitlines()[-1] == "[]", proc.stdout + proc.stderr
