"""Ray: starting or joining a cluster, once per process.

``connect()`` starts a local Ray instance, or joins the cluster at ``address`` (or the
``RAY_ADDRESS`` environment variable). A malformed address, or one where no Ray answers,
raises ConfigError("--address", ...) within seconds, before ``ray.init`` waits on it:
the address is asked, over HTTP/2, the first gRPC call Ray itself makes there
(:data:`GCS_CALL`; :data:`CLIENT_CALL` for a ``ray://`` Ray Client server), and only a
reply that parses as Ray's answer passes. Ray is an optional dependency (``pip install
trajtrack[ray]``).
"""

from __future__ import annotations

import os
import signal
import socket
import threading
import time
from typing import Any

from .errors import ConfigError
from .validation import shown

TASK_RETRIES = 3  # a task whose worker dies is run again, up to this many times
MOST_WORKERS = 1024  # Ray actors of one GPI solve
PROBE_TIMEOUT_S = 3.0  # to connect, and again to get the reply of the probing call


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


def _varint(data: bytes, i: int) -> tuple[int | None, int]:
    value = shift = 0
    while i < len(data) and shift < 64:
        value |= (data[i] & 0x7F) << shift
        i, shift = i + 1, shift + 7
        if not data[i - 1] & 0x80:
            return value, i
    return None, i


def protobuf_fields(message: bytes) -> dict[int, list[int | bytes]] | None:
    """The fields of a protobuf message, {number: [values]} (varints as ints, the other
    wire types as bytes); None if ``message`` is not a well-formed one."""
    fields: dict[int, list[int | bytes]] = {}
    i = 0
    while i < len(message):
        key, i = _varint(message, i)
        if key is None or key >> 3 == 0:
            return None
        wire = key & 7
        if wire == 0:
            value, i = _varint(message, i)
        elif wire == 2:
            n, i = _varint(message, i)
            value, i = (None, i) if n is None or i + n > len(message) else (message[i:i + n], i + n)
        elif wire in (1, 5):
            n = 8 if wire == 1 else 4
            value, i = (None, i) if i + n > len(message) else (message[i:i + n], i + n)
        else:
            return None
        if value is None:
            return None
        fields.setdefault(key >> 3, []).append(value)
    return fields


# (gRPC method, request message, test of the reply's fields): what ray.init asks first
GCS_CALL = ("/ray.rpc.NodeInfoGcsService/GetClusterId", b"",          # reply: status = 1, cluster_id = 2
            lambda f: any(isinstance(v, bytes) and v for v in f.get(2, ())))
CLIENT_CALL = ("/ray.rpc.RayletDriver/ClusterInfo", b"\x08\x06",      # type = PING; reply: json = 2, "{}"
               lambda f: f.get(2) == [b"{}"])

DATA, HEADERS, RST_STREAM, SETTINGS, PING, GOAWAY = 0, 1, 3, 4, 6, 7   # HTTP/2 frame types
END_STREAM, ACK, END_HEADERS, PADDED = 0x1, 0x1, 0x4, 0x8              # HTTP/2 frame flags
MOST_FRAME = 16384                                                     # HTTP/2's default frame size
MOST_REPLY = 2**20                                                     # bytes of a reply accepted
PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n"


def _frame(kind: int, flags: int, stream: int, payload: bytes = b"") -> bytes:
    return len(payload).to_bytes(3, "big") + bytes((kind, flags)) + stream.to_bytes(4, "big") + payload


def _hpack_int(value: int, bits: int, first: int = 0) -> bytes:
    """An HPACK integer with a ``bits``-bit prefix (RFC 7541 §5.1)."""
    most = (1 << bits) - 1
    if value < most:
        return bytes((first | value,))
    out, value = [first | most], value - most
    while value >= 128:
        out, value = out + [value % 128 + 128], value // 128
    return bytes(out + [value])


def _hpack_str(text: str) -> bytes:
    data = text.encode()
    return _hpack_int(len(data), 7) + data   # a literal, not Huffman-coded


def _request_headers(authority: str, path: str, extra: dict[str, str]) -> bytes:
    """An HPACK block for a gRPC call: static-table names, literal values, nothing indexed."""
    block = b"\x83\x86"                                              # :method POST, :scheme http
    for index, value in ((4, path), (1, authority), (31, "application/grpc")):   # :path, :authority
        block += _hpack_int(index, 4) + _hpack_str(value)
    for name, value in {"te": "trailers", **extra}.items():
        block += b"\x00" + _hpack_str(name.lower()) + _hpack_str(value)   # HTTP/2 names are lower case
    return block


def _read(conn: socket.socket, n: int, deadline: float) -> bytes | None:
    """``n`` bytes from ``conn``, or None if it closes first; socket.timeout at ``deadline``."""
    data = b""
    while len(data) < n:
        conn.settimeout(max(deadline - time.monotonic(), 1e-3))
        chunk = conn.recv(n - len(data))
        if not chunk:
            return None
        data += chunk
    return data


def _reply(conn: socket.socket, deadline: float) -> bytes | None:
    """The first gRPC message the server sends on stream 1, acknowledging its SETTINGS and
    PINGs meanwhile; None at anything else that ends the stream first."""
    data, first = b"", True
    while (head := _read(conn, 9, deadline)) is not None:
        length, kind, flags = int.from_bytes(head[:3], "big"), head[3], head[4]
        stream = int.from_bytes(head[5:], "big") & 0x7FFFFFFF
        if length > MOST_FRAME or (first and kind != SETTINGS):   # a server's first frame is SETTINGS
            return None
        first = False
        payload = _read(conn, length, deadline)
        if payload is None or kind == GOAWAY or (stream == 1 and kind == RST_STREAM):
            return None
        if kind in (SETTINGS, PING) and not flags & ACK:
            conn.sendall(_frame(kind, ACK, 0, payload if kind == PING else b""))
        if stream == 1 and kind == DATA:
            data += payload[1:len(payload) - payload[0]] if flags & PADDED and payload else payload
            n = int.from_bytes(data[1:5], "big") if len(data) >= 5 else -1
            if n > MOST_REPLY:
                return None
            if 0 <= n <= len(data) - 5:
                return data[5:5 + n] if data[0] == 0 else None        # flag 0: not compressed
        if stream == 1 and flags & END_STREAM:                       # trailers, or the end, before a message
            return None
    return None


def grpc_call(host: str, port: int, method: str, request: bytes, headers: dict[str, str] | None = None,
              timeout: float = PROBE_TIMEOUT_S) -> bytes | None:
    """One unary gRPC call over plain HTTP/2: the reply message, or None when the server
    gives none within ``timeout`` s (not HTTP/2, an error status, no answer, closed).
    OSError when nothing can be connected to."""
    authority = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
    with socket.create_connection((host, port), timeout=timeout) as conn:
        try:
            conn.sendall(PREFACE + _frame(SETTINGS, 0, 0)
                         + _frame(HEADERS, END_HEADERS, 1, _request_headers(authority, method, headers or {}))
                         + _frame(DATA, END_STREAM, 1, b"\x00" + len(request).to_bytes(4, "big") + request))
            return _reply(conn, time.monotonic() + timeout)
        except OSError:   # timed out, reset, or closed while writing
            return None


def _auth_headers(ray) -> dict[str, str]:
    """The token header Ray's own gRPC clients send when token authentication is on."""
    try:
        loader = ray._raylet.AuthenticationTokenLoader.instance()
        return dict(loader.get_token_for_http_header()) if loader.has_token() else {}
    except Exception:   # a Ray without token authentication
        return {}


def _check_address(address: str, ray=None) -> None:
    """Reject a malformed host:port, one where nothing listens, or one where something
    listens but does not answer Ray's first call as Ray does, before Ray waits on it."""
    if address in ("auto", "local"):
        return
    client = address.startswith("ray://")
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not (port.isdigit() and len(port) <= 5) or not 0 < int(port) < 65536:
        raise ConfigError("--address", f"expected HOST:PORT, ray://HOST:PORT or auto, got {shown(address)}")
    method, request, accept = CLIENT_CALL if client else GCS_CALL
    try:
        reply = grpc_call(host.strip("[]"), int(port), method, request, _auth_headers(ray) if ray else {},
                          PROBE_TIMEOUT_S)
    except (OSError, UnicodeError) as exc:
        raise ConfigError("--address", f"no Ray cluster reachable at {address} "
                                       f"({getattr(exc, 'strerror', None) or exc})") from None
    fields = protobuf_fields(reply) if reply is not None else None
    if fields is None or not accept(fields):
        what = "Ray Client server" if client else "Ray cluster"
        raise ConfigError("--address", f"something answers at {address}, but not a {what}: no Ray reply to "
                                       f"{method.rpartition('/')[2]} (waited up to {PROBE_TIMEOUT_S:g} s)")


def connect(address: str | None = None, num_cpus: int | None = None) -> Any:
    """Start or join Ray once per process; returns the ``ray`` module.

    ``address`` None (and no RAY_ADDRESS): a local instance with ``num_cpus`` CPUs
    (default: all). Otherwise the cluster at that address.
    """
    ray = import_ray()
    address = address or os.environ.get("RAY_ADDRESS") or None
    if address:
        _check_address(address, ray)
    if ray.is_initialized():
        return ray
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
    if address:
        kwargs["address"] = address
    else:
        kwargs["num_cpus"] = num_cpus or os.cpu_count()
    sigterm = signal.getsignal(signal.SIGTERM)
    try:
        ray.init(**kwargs)
    except ImportError as exc:   # ray:// needs the Ray Client's packages
        raise ConfigError("--address", f"{address} needs Ray Client: pip install 'ray[client]' ({exc})") from None
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise ConfigError("--address", f"cannot start or join Ray ({str(exc).splitlines()[0]})") from None
    finally:   # ray.init installs a SIGTERM handler that exits: the caller's own (an interrupt guard) comes back
        if threading.current_thread() is threading.main_thread() and sigterm not in (None, signal.SIG_DFL):
            signal.signal(signal.SIGTERM, sigterm)
    return ray
