"""Helpers of the zenoh tests."""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

from cosim import testing


def with_transport(cfg: dict[str, Any], kind: str) -> dict[str, Any]:
    c = copy.deepcopy(cfg)
    c["sim"]["transport"] = kind
    return c


def run_closed(cfg: dict[str, Any]) -> Any:
    """The result of a run of ``cfg`` in this process, its transport closed after."""
    return testing.run(cfg)


def run_pieces(cwd: Path, coordinator: list[str], agents: list[list[str]], timeout: float
               ) -> tuple[list[int], list[str]]:
    """``cosim coordinator *coordinator`` and a ``cosim agent *args`` for each of ``agents``,
    run in ``cwd`` until each exits (at most ``timeout`` s, wall; one still running then is
    killed): the agents' and then the coordinator's exit codes and standard errors."""
    cosim = [sys.executable, "-m", "cosim"]
    pipes: dict[str, Any] = {"cwd": cwd, "stdin": subprocess.DEVNULL, "stdout": subprocess.PIPE,
                             "stderr": subprocess.PIPE, "text": True}
    coord = subprocess.Popen([*cosim, "coordinator", *coordinator], **pipes)
    procs = [subprocess.Popen([*cosim, "agent", *a], **pipes) for a in agents]
    try:
        codes = [p.wait(timeout=timeout) for p in (*procs, coord)]
    finally:
        for p in (*procs, coord):
            if p.poll() is None:
                p.kill()
        errs = [p.communicate()[1] for p in (*procs, coord)]
    return codes, errs


def assert_identical(a: Any, b: Any, *, but_rejections: bool = False) -> None:
    """Summary figures (wall-clock ones aside) equal, every time series array equal;
    ``but_rejections``: the counters of foreign input aside (:func:`without_rejections`)."""
    if but_rejections:
        a, b = without_rejections(a), without_rejections(b)
    cmp = testing.compare(a, b)
    assert cmp.identical, str(cmp)
    assert set(a.timeseries) == set(b.timeseries)
    for k in a.timeseries:
        assert np.array_equal(a.timeseries[k], b.timeseries[k], equal_nan=True), k
    for k in set(a.summary) - testing.WALL_KEYS - testing.CONFIG_KEYS:
        assert a.summary[k] == b.summary[k], k


#: every kind of fault that keeps the lookahead (they only add delay), with restarts
FAULTS = {
    "sim": {"duration": 0.3},
    "faults": [
        {"kind": "spoof", "agent": 3, "as_agent": 6, "start": 0.05, "end": 0.1},
        {"kind": "clock_offset", "agent": 1, "offset_ms": 5.0, "start": 0.1, "end": 0.15},
        {"kind": "corrupt", "fraction": 0.05},
        {"kind": "duplicate", "fraction": 0.05},
        {"kind": "reorder", "fraction": 0.05, "extra_ms": 3.0},
        {"kind": "blackout", "link": [0, 4], "start": 0.1, "end": 0.2},
        {"kind": "crash", "agent": 8, "start": 0.2, "restart": 0.25},
    ],
}


def without_rejections(res: Any) -> Any:
    """``res`` with the counters of foreign input (``packets.foreign``,
    ``packets.foreign_by_reason``) taken out: what garbage or an attack may change."""
    from cosim.sim.kernel import Result

    s = copy.deepcopy(res.summary)
    for k in ("foreign", "foreign_by_reason"):
        s.get("packets", {}).pop(k, None)
    return Result(res.cfg, s, res.timeseries)


class Outsider:
    """A zenoh client of a run's router that knows the run id and nothing else: it
    subscribes to some of the run's keys and publishes what it likes, from a thread
    (``react`` to every sample seen, ``act`` about every 20 ms) until closed."""

    def __init__(self, endpoint: str, run_id: str, listen: tuple[str, ...] = (), mode: str = "client") -> None:
        import queue
        import threading

        from cosim.net import wire, zsession

        self.keys = zsession.Keys(run_id)
        self.run = wire.run_hash(run_id)
        self.q: queue.SimpleQueue[zsession.Item] = queue.SimpleQueue()
        spec = zsession.SessionSpec(mode=mode, connect=(endpoint,)) if mode == "client" else \
            zsession.SessionSpec(mode=mode, connect=(endpoint,), listen=(zsession.loopback(zsession.free_port()),))
        self.z = zsession.open_session(spec)
        self.subs = [self.z.declare_subscriber(k, zsession.queue_handler(self.q, k)) for k in listen]
        self.stop = threading.Event()
        self.count = 0  #: puts so far
        self.thread = threading.Thread(target=self._main, daemon=True)

    def start(self) -> Outsider:
        self.thread.start()
        return self

    def put(self, key: str, payload: bytes) -> None:
        self.z.put(key, payload)
        self.count += 1

    def react(self, key: str, payload: bytes) -> None:
        """A sample of one of the subscribed keys was seen."""

    def act(self) -> None:
        """Called about every 20 ms."""

    def _main(self) -> None:
        import queue
        import time

        deadline = time.monotonic() + 300
        next_act = 0.0
        while not self.stop.is_set() and time.monotonic() < deadline:
            try:
                _, key, payload, _ = self.q.get(timeout=0.02)
                self.react(key, payload)
            except queue.Empty:
                pass
            if time.monotonic() >= next_act:
                next_act = time.monotonic() + 0.02
                self.act()

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=10)
        for s in self.subs:
            s.undeclare()
        self.z.close()


def secret_file(folder: Any, name: str = "secret") -> Any:
    """A fresh secret in ``folder/name`` (mode 600), as ``cosim coordinator`` makes one."""
    from pathlib import Path

    from cosim.net import auth

    return auth.write_secret_file(Path(folder) / name, auth.new_secret())


class Pub:
    """A publisher that keeps what is put on it."""

    def __init__(self) -> None:
        self.puts: list[bytes] = []

    def put(self, payload: bytes) -> None:
        self.puts.append(payload)

    def undeclare(self) -> None:
        return None


class FakeSession:
    """What the pieces of a deployment use of a zenoh session, without zenoh: publishers
    that keep what is put on them, and liveliness queries answered from :attr:`tokens`
    (the keys on which a token is declared now; ``answer`` False: every query fails, as
    one that gets no answer in time), each query kept in :attr:`asked`."""

    def __init__(self, tokens: tuple[str, ...] = (), answer: bool = True) -> None:
        self.tokens = set(tokens)
        self.answer = answer
        self.asked: list[str] = []
        self.pubs: list[Pub] = []

    def declare_publisher(self, *_: Any, **__: Any) -> Pub:
        self.pubs.append(Pub())
        return self.pubs[-1]

    def liveliness(self) -> FakeSession:
        return self

    def get(self, key: str, timeout: float | None = None) -> list[Any]:
        import types

        import zenoh

        self.asked.append(key)
        if not self.answer:
            raise zenoh.ZError("timed out")
        return [types.SimpleNamespace(ok=types.SimpleNamespace(key_expr=key))] if key in self.tokens else []
