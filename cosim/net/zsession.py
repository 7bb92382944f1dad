"""Zenoh configuration shared by the transports and the deployment commands.

The command-line flag group is the one of the zenoh-python examples (``--mode``,
``--connect``, ``--listen``, ``--config`` for a JSON5 zenoh configuration, which
is how TLS and access control are turned on, and ``--cfg KEY:VALUE``). Without
``--config`` the defaults are loopback only: explicit ``tcp/127.0.0.1:<port>``
endpoints and multicast scouting off, so nothing listens beyond this machine
unless asked to.

Key expressions of a run (``R = cosim/<run_id>``) are built by :class:`Keys`.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import re
import socket
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from time import monotonic, perf_counter
from typing import Any, Protocol

from cosim.errors import ConfigError

DEFAULT_PORT = 7447  #: zenoh's usual port; the coordinator listens here unless told otherwise
#: fewer Tokio threads than zenoh's default: on a small machine every extra thread is a context switch
RUNTIME_ENV = "(rx: (worker_threads: 1), acc: (handover: app), net: (handover: app))"


def loopback(port: int) -> str:
    """The TCP endpoint ``tcp/127.0.0.1:<port>``."""
    return f"tcp/127.0.0.1:{port}"


def free_port() -> int:
    """A TCP port on 127.0.0.1 free right now (bind to port 0 and read it back)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def tune_runtime() -> None:
    """Size zenoh's thread pools for a small machine unless ``ZENOH_RUNTIME`` is set.

    Must run before the first session of the process is opened (zenoh reads the
    variable once)."""
    os.environ.setdefault("ZENOH_RUNTIME", RUNTIME_ENV)


def add_zenoh_arguments(p: argparse.ArgumentParser, *, mode: str, listen: bool, connect: bool) -> None:
    """The zenoh-python examples' flag group; ``mode`` is the default session mode
    and ``listen``/``connect`` say which default endpoint the command uses."""
    g = p.add_argument_group("zenoh session (defaults: loopback only, no multicast scouting)")
    g.add_argument("--mode", "-m", choices=("peer", "client", "router"), default=None,
                   help=f"zenoh session mode (default: {mode})")
    g.add_argument("--connect", "-e", metavar="ENDPOINT", action="append", default=None,
                   help="endpoint to connect to (repeatable)"
                   + (f"; default {loopback(DEFAULT_PORT)}" if connect else ""))
    g.add_argument("--listen", "-l", metavar="ENDPOINT", action="append", default=None,
                   help="endpoint to listen on (repeatable)"
                   + (f"; default {loopback(DEFAULT_PORT)}" if listen else ""))
    g.add_argument("--config", "-c", dest="zenoh_config", metavar="FILE", default=None,
                   help="zenoh JSON5 configuration file (TLS, access control, ...); the flags above override it")
    g.add_argument("--cfg", dest="zenoh_cfg", metavar="KEY:VALUE", action="append", default=[],
                   help="one zenoh configuration change, KEY a config path and VALUE JSON5 (repeatable), "
                        "e.g. --cfg 'transport/unicast/max_links:2'")
    p.set_defaults(_zenoh_mode=mode, _zenoh_listen=listen, _zenoh_connect=connect)


@dataclass(frozen=True)
class SessionSpec:
    """What a zenoh session is opened with (picklable, printable, passed to children)."""

    mode: str = "peer"
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    config_file: str | None = None
    cfg: tuple[str, ...] = ()
    #: how long opening the session keeps trying to reach ``connect``, s (then it fails)
    connect_timeout_s: float = 30.0

    def argv(self) -> list[str]:
        """The command-line flags that reproduce this spec (for a child process)."""
        out = ["--mode", self.mode]
        for e in self.connect:
            out += ["--connect", e]
        for e in self.listen:
            out += ["--listen", e]
        if self.config_file:
            out += ["--config", self.config_file]
        for c in self.cfg:
            out += ["--cfg", c]
        return out

    def config(self, config_name: str = "--config") -> Any:
        """A ``zenoh.Config`` for this spec; :class:`~cosim.errors.ConfigError` naming the
        flag (``config_name`` for the file) whose value zenoh refuses."""
        import zenoh

        def step(what: str, call: Callable[[], Any]) -> Any:
            try:
                return call()
            except zenoh.ZError as e:
                raise ConfigError(f"{what}: {zenoh_text(e)}") from None

        if self.config_file:
            conf = step(f"{config_name} {self.config_file!r} is not a zenoh JSON5 configuration",
                        partial(zenoh.Config.from_file, self.config_file))
        else:
            conf = zenoh.Config()
            conf.insert_json5("scouting/multicast/enabled", "false")
            conf.insert_json5("listen/endpoints", "[]")
        conf.insert_json5("mode", json.dumps(self.mode))
        if self.connect:
            step(f"--connect {list(self.connect)}",
                 partial(conf.insert_json5, "connect/endpoints", json.dumps(list(self.connect))))
            # a client or peer started before its router keeps trying for a while
            conf.insert_json5("connect/timeout_ms", str(max(1, round(self.connect_timeout_s * 1000))))
            conf.insert_json5("connect/exit_on_failure", "true")
        if self.listen:
            step(f"--listen {list(self.listen)}",
                 partial(conf.insert_json5, "listen/endpoints", json.dumps(list(self.listen))))
        for item in self.cfg:
            key, sep, value = item.partition(":")
            if not sep or not key:
                raise ConfigError(f"--cfg expects KEY:VALUE, got {item!r}")
            step(f"--cfg {item!r}", partial(conf.insert_json5, key, value))
        return conf


def zenoh_text(e: BaseException) -> str:
    """A zenoh error as one line, without the Rust source locations it carries."""
    return " ".join(re.sub(r"\s+at \S+\.rs:\d+\.?", "", str(e)).split())


def check_spec(spec: SessionSpec, config_name: str = "--config") -> None:
    """Check the endpoints of ``spec`` (:func:`check_endpoints`) and build its zenoh
    configuration without opening a session: :class:`~cosim.errors.ConfigError` (bad
    input, exit 2) if an endpoint is malformed or zenoh refuses the file (``config_name``:
    the flag or variable that named it) or a flag's value."""
    check_endpoints(spec)
    spec.config(config_name)


def spec_from_args(args: argparse.Namespace, *, port: int = DEFAULT_PORT) -> SessionSpec:
    """The session spec from the flag group (see :func:`add_zenoh_arguments`)."""
    mode = args.mode or args._zenoh_mode
    connect = tuple(args.connect or ())
    listen = tuple(args.listen or ())
    if not args.zenoh_config:
        if not connect and args._zenoh_connect:
            connect = (loopback(port),)
        if not listen and args._zenoh_listen:
            listen = (loopback(port),)
    return SessionSpec(mode, connect, listen, args.zenoh_config, tuple(args.zenoh_cfg))


class SessionError(RuntimeError):
    """A zenoh session could not be opened (the message names the endpoints)."""


def open_session(spec: SessionSpec) -> Any:
    """Open a zenoh session (the caller closes it: ``with open_session(s) as z``)."""
    import zenoh

    tune_runtime()
    zenoh.init_log_from_env_or("error")
    try:
        return zenoh.open(spec.config())
    except zenoh.ZError as e:
        where = "; ".join(x for x in (
            f"mode {spec.mode}",
            f"listen {list(spec.listen)}" if spec.listen else "",
            f"connect {list(spec.connect)}" if spec.connect else "",
            f"config {spec.config_file}" if spec.config_file else "") if x)
        raise SessionError(f"cannot open a zenoh session ({where}): {zenoh_text(e)}") from None


Item = tuple[str, str, bytes, float]  # (tag, key expression, payload, time.perf_counter() at arrival)


class ItemQueue(Protocol):
    """What reads items: a :class:`queue.SimpleQueue` of them, or an agent process's
    :class:`cosim.deploy.inbox.Inbox`."""

    def get(self, *, timeout: float | None = None) -> Item: ...

    def get_nowait(self) -> Item: ...

    def empty(self) -> bool: ...


def queue_handler(q: queue.SimpleQueue[Item], tag: str) -> Any:
    """A subscriber handler that only hands ``(tag, key, payload bytes, arrival)`` to ``q``.

    Nothing blocks and nothing calls zenoh in the callback: the simulation reads
    ``q`` (``SimpleQueue.put`` never blocks). The callback runs on zenoh's
    receive thread, not on an extra Python thread."""
    import zenoh

    def cb(sample: Any) -> None:
        q.put((tag, str(sample.key_expr), sample.payload.to_bytes(), perf_counter()))

    try:
        return zenoh.handlers.Callback(cb, indirect=False)
    except TypeError:  # a zenoh without the (unstable) indirect flag
        return zenoh.handlers.Callback(cb)


def liveliness_handler(q: queue.SimpleQueue[Item], tag: str) -> Any:
    """Like :func:`queue_handler` for liveliness samples: payload ``b"+"`` when a
    token appears and ``b"-"`` when it goes."""
    import zenoh

    def cb(sample: Any) -> None:
        q.put((tag, str(sample.key_expr), b"+" if sample.kind == zenoh.SampleKind.PUT else b"-",
               perf_counter()))

    try:
        return zenoh.handlers.Callback(cb, indirect=False)
    except TypeError:
        return zenoh.handlers.Callback(cb)


#: how long a query for a liveliness token (:func:`token_declared`) may take before it proves nothing, s
LIVELINESS_QUERY_S = 2.0


def token_declared(session: Any, key: str, timeout_s: float = LIVELINESS_QUERY_S) -> bool | None:
    """Whether a liveliness token is declared on exactly ``key`` now, by anyone: asked of
    zenoh (``session.liveliness().get``). True; False (the query was answered, and no
    token is there); or None (no answer within ``timeout_s`` s, or the query failed: that
    proves nothing either way).

    A token's going (a ``-`` sample) is only a hint: anyone who reaches the router may
    declare and undeclare tokens on any key. But no one can undeclare another session's
    token, so no token left on the key after the hint proves that the session which held
    the real one is gone (process killed, session closed or cut off)."""
    import zenoh

    t0 = monotonic()
    try:
        replies = session.liveliness().get(key, timeout=timeout_s)
        found = any(r.ok is not None and str(r.ok.key_expr) == key for r in replies)
    except zenoh.ZError:
        return None
    if found:
        return True
    return None if monotonic() - t0 >= 0.9 * timeout_s else False  # a query that ran out of time: no answer


def key_id(chunk: str) -> int | None:
    """The id (of a process, an agent, a life) that one chunk of a key spells, if it is
    spelled as :class:`Keys` spells ids: decimal digits, no sign and no leading zero (``0``
    is ``0``), at most 9 of them; None for any other spelling (``00``, ``05``, ``+5``, ``²``):
    such a key is no process's, and what comes on it is foreign."""
    if 0 < len(chunk) <= 9 and chunk.isascii() and chunk.isdigit() and (chunk == "0" or chunk[0] != "0"):
        return int(chunk)
    return None


class Keys:
    """The key expressions of one run (``R = cosim/<run_id>``)."""

    def __init__(self, run_id: str) -> None:
        check_run_id(run_id)
        self.run_id = run_id
        self.root = f"cosim/{run_id}"

    def state(self, agent: int | str) -> str:
        """Beacon records of one agent (every beacon, or the latest at the status rate)."""
        return f"{self.root}/agents/{agent}/state"

    def win(self, proc: int | str) -> str:
        """Window batches of one agent process (to the others)."""
        return f"{self.root}/win/{proc}"

    @property
    def ctl(self) -> str:
        """Control messages (JSON), coordinator to agent processes."""
        return f"{self.root}/ctl"

    def warm(self, proc: int | str) -> str:
        """Warm-up puts of a real-time process, before its clock starts (never read:
        :func:`cosim.deploy.realtime.warm_path`)."""
        return f"{self.root}/warm/{proc}"

    def hello(self, proc: int | str) -> str:
        """Agent process to coordinator: JSON (hello, ready, error)."""
        return f"{self.root}/hello/{proc}"

    def status(self, proc: int | str) -> str:
        """Low-rate JSON status of a process (``coordinator`` or an agent process)."""
        return f"{self.root}/status/{proc}"

    def result(self, proc: int | str) -> str:
        """An agent process's final recordings and counters."""
        return f"{self.root}/result/{proc}"

    def replay(self, proc: int | str) -> str:
        """Coordinator to a new life of a process (after a crash): the windows to replay."""
        return f"{self.root}/replay/{proc}"

    def alive(self, who: str) -> str:
        """Liveliness token of ``coordinator``, ``proc/<p>`` (life 0) or ``proc/<p>/<life>``."""
        return f"{self.root}/alive/{who}"


def check_run_id(run_id: str, name: str = "run id") -> None:
    """A run id is one key-expression chunk: 1 to 64 letters, digits, ``-``, ``_``,
    ``.``; :class:`~cosim.errors.ConfigError` (``name``: the flag or variable) if not."""
    ok = 0 < len(run_id) <= 64 and all(c.isalnum() or c in "-_." for c in run_id)
    if not ok:
        raise ConfigError(f"{name} must be 1 to 64 letters, digits, '-', '_' or '.', got {run_id!r}")


def drain(q: ItemQueue, handle: Callable[[Item], None], limit: int = 1 << 30) -> int:
    """Hand every item already in ``q`` to ``handle`` (no waiting); returns how many."""
    k = 0
    while k < limit:
        if q.empty():  # most often: no exception raised and caught to learn it
            return k
        try:
            item = q.get_nowait()
        except queue.Empty:
            return k
        handle(item)
        k += 1
    return k


#: the zenoh link protocols whose address is HOST:PORT
HOST_PORT = ("tcp", "udp", "tls", "quic", "ws")


def check_endpoints(spec: SessionSpec) -> None:
    """Every ``--listen`` and ``--connect`` endpoint of ``spec`` a well-formed one, before
    anything is claimed or opened (:class:`~cosim.errors.ConfigError`, exit 2): a host that
    is an IP address is a valid one (IPv4: four octets 0..255; IPv6 in brackets), and a
    port is 1..65535 (0 too to listen on: a free port). Host names are left to zenoh."""
    import ipaddress

    for flag, endpoints in (("--listen", spec.listen), ("--connect", spec.connect)):
        for e in endpoints:
            proto, _, address = e.partition("/")
            if proto not in HOST_PORT:
                continue
            host, _, port = address.split("?")[0].split("#")[0].rpartition(":")
            lowest = 0 if flag == "--listen" else 1
            if not (port.isdigit() and lowest <= int(port) <= 65535):
                raise ConfigError(f"{flag} {e}: the port must be {lowest} to 65535, got {port!r}")
            try:
                if host.startswith("["):
                    ipaddress.IPv6Address(host.removeprefix("[").removesuffix("]"))
                elif host and all(c.isdigit() or c == "." for c in host):
                    ipaddress.IPv4Address(host)
            except ValueError as why:
                raise ConfigError(f"{flag} {e}: {why}") from None
            if not host:
                raise ConfigError(f"{flag} {e}: no host before the port ({proto}/HOST:PORT)")
