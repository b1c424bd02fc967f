"""Ray: starting or joining a cluster, once per process.

``connect()`` starts a local Ray instance, or joins the cluster at ``address`` (or the
``RAY_ADDRESS`` environment variable). A malformed or unreachable address raises
ConfigError("--address", ...). Ray is an optional dependency (``pip install trajtrack[ray]``).
"""

from __future__ import annotations

import os
import socket
from typing import Any

from .errors import ConfigError

TASK_RETRIES = 3  # a task whose worker dies is run again, up to this many times


def import_ray():
    """The ``ray`` module, or ConfigError telling how to install it.

    A local instance needs no token file: RAY_AUTH_MODE defaults to "disabled" here, before
    the import, since Ray 2.61 reads it when imported (set after, the driver expects a token
    the instance it starts does not use, and ray.init fails). Importing ray before trajtrack
    does so skips that default."""
    os.environ.setdefault("RAY_AUTH_MODE", "disabled")
    try:
        import ray
    except ImportError:
        raise ConfigError("--ray", "Ray is not installed: pip install 'trajtrack[ray]'") from None
    return ray


def _check_address(address: str) -> None:
    """Reject a malformed host:port, or one where nothing listens, before Ray waits on it."""
    if address in ("auto", "local"):
        return
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError("--address", f"expected HOST:PORT, ray://HOST:PORT or auto, got {address!r}")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=3.0) as conn:
            speaks_grpc = _answers_http2(conn)
    except OSError as exc:
        raise ConfigError("--address", f"no Ray cluster reachable at {address} ({exc.strerror or exc})") from None
    if not speaks_grpc:
        raise ConfigError("--address", f"something answers at {address}, but not a Ray cluster (no gRPC endpoint)")


HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + b"\x00\x00\x00\x04\x00\x00\x00\x00\x00"


def _answers_http2(conn: socket.socket, timeout: float = 2.0) -> bool:
    """Whether the server on ``conn`` speaks HTTP/2, as Ray's gRPC endpoints do: sent the
    client preface and an empty SETTINGS frame, it answers with a SETTINGS frame (type 4 on
    stream 0). An HTTP/1 service answers text, or nothing, or closes."""
    conn.settimeout(timeout)
    try:
        conn.sendall(HTTP2_PREFACE)
        head = b""
        while len(head) < 9:
            chunk = conn.recv(9 - len(head))
            if not chunk:
                return False
            head += chunk
    except OSError:
        return False
    return head[3] == 0x04 and head[5:9] == b"\x00\x00\x00\x00"


def connect(address: str | None = None, num_cpus: int | None = None) -> Any:
    """Start or join Ray once per process; returns the ``ray`` module.

    ``address`` None (and no RAY_ADDRESS): a local instance with ``num_cpus`` CPUs
    (default: all). Otherwise the cluster at that address.
    """
    ray = import_ray()
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address:
        _check_address(address)
    if ray.is_initialized():
        return ray
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
    if address:
        kwargs["address"] = address
    else:
        kwargs["num_cpus"] = num_cpus or os.cpu_count()
    try:
        ray.init(**kwargs)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise ConfigError("--address", f"cannot start or join Ray ({str(exc).splitlines()[0]})") from None
    return ray
