"""A process sends its batch of a new life's first live window again once that new life's
own batch of it arrives: the coordinator's ``restart`` and the new life's subscriber
reach a process by different paths, so a batch sent again on ``restart`` alone can be
published before the new life listens and never reach it (the deployed soak hung so,
about one run in two, with every process waiting for another's batch)."""

from __future__ import annotations

import queue
from typing import Any

import numpy as np

from cosim import config
from cosim.config import build
from cosim.deploy.control import ControlReader
from cosim.deploy.peers import Peers
from cosim.deploy.sync import WindowPlan, WindowTransport
from cosim.net import auth, wire, zsession
from cosim.net.medium import Medium
from radios import Radio

RUN = "resend-test"
KEYS = zsession.Keys(RUN)
A = auth.RunAuth(b"k" * 32, RUN)
NEW = "cd" * 8  # the instance of process 5's new life


class _Pub:
    def __init__(self) -> None:
        self.puts: list[bytes] = []

    def put(self, payload: bytes) -> None:
        self.puts.append(payload)


class _Session:
    def declare_publisher(self, *_: Any, **__: Any) -> _Pub:
        return _Pub()


def _batch(p: int, w: int, instance: str) -> bytes:
    rows = np.zeros((1, wire.ROW_WIDTH))
    rows[:, 0] = p
    if wire.ORIGIN is not None:
        rows[:, wire.ORIGIN] = p
    return A.channel("batch", KEYS.win(p), instance).seal(wire.encode_batch(rows, wire.run_hash(RUN), p, w, w, w + 1))


def test_the_batch_goes_again_when_the_new_life_is_heard() -> None:
    cfg = config.resolve({}, ["sim.duration=0.1"])
    medium = Medium(Radio(build.radio(cfg), 1, 10), 1e-3)
    plan = WindowPlan(proc=0, procs={0: [0, 1, 2, 3, 4], 5: [5, 6, 7, 8, 9]}, window_ticks=1, total_ticks=100,
                      timeout_s=1.0, status_ticks=100)
    # process 5 dies after window 1 and runs live again from window 3
    peers = Peers(A, KEYS, 0, {0: "ab" * 8, 5: "ef" * 8}, plan.schedule, medium.counters.foreign, {5: (1, 3)})
    tr = WindowTransport(medium, _Session(), KEYS, plan, queue.SimpleQueue(), 10, 1e-3,
                         batch_ch=A.channel("batch", KEYS.win(0), "ab" * 8), peers=peers,
                         ctl=ControlReader(A.channel("ctl", KEYS.ctl), {}),
                         coord_ch=A.channel("status", KEYS.status("coordinator")))
    pub = tr._pub
    tr._w, tr._sent = 3, (3, b"my batch of window 3")
    tr.control({"type": "restart", "proc": 5, "life": 1, "instances": {"5": NEW}, "resume_window": 3})
    assert pub.puts == [b"my batch of window 3"]  # sent again on the restart (it may miss the new life)
    tr._handle(("win", KEYS.win(5), _batch(5, 3, NEW), 0.0))
    assert peers.has(3, 5)
    assert pub.puts == [b"my batch of window 3"] * 2  # and again: the new life listens now
    tr._handle(("win", KEYS.win(5), _batch(5, 3, NEW), 0.0))  # its batch again: known, nothing more
    tr._sent = (4, b"my batch of window 4")
    tr._handle(("win", KEYS.win(5), _batch(5, 4, NEW), 0.0))  # a later window: no need
    assert pub.puts == [b"my batch of window 3"] * 2
    assert medium.counters.foreign.get("window", 0) == 0
