"""``sim.transport = "zenoh"`` in one process: the results of ``inproc``, bit for bit."""

from __future__ import annotations

import queue
import time
from typing import Any

import pytest

from cosim.net import wire, zsession
from cosim.net.zenoh_transport import TransportError, ZenohTransport
from cosim.sim.kernel import Simulation
from tests.zenoh.zhelpers import FAULTS, assert_identical, run_closed, with_transport


def test_zenoh_equals_inproc_bit_for_bit(short_paper: dict[str, Any]) -> None:
    a = run_closed(with_transport(short_paper, "inproc"))
    b = run_closed(with_transport(short_paper, "zenoh"))
    assert b.summary["transport"] == "zenoh"
    assert b.summary["packets"]["sent"] > 0 and b.summary["packets"]["lost"] > 0
    assert b.summary["packets"]["rejected"] == 0
    assert_identical(a, b)


@pytest.mark.parametrize("sets", [
    ["esc.j_source=\"packets\"", "radio.preset=\"wifi-adhoc\"", "radio.extra_loss=0.1"],
    ["radio.burst_p_gb=0.05", "radio.latency_ms=3", "radio.jitter_ms=4", "radio.delay_kind=\"uniform\""],
    ["esc.j_source=\"packets\"", "estimator.kind=\"snr\"", "estimator.tau=0.05"],  # the SNR, measured at the receiver
])
def test_zenoh_equals_inproc_with_delays_and_bursts(sets: list[str]) -> None:
    from cosim import config

    cfg = config.resolve({}, ["sim.duration=0.3", *sets])
    assert_identical(run_closed(with_transport(cfg, "inproc")), run_closed(with_transport(cfg, "zenoh")))


def test_zenoh_equals_inproc_under_faults() -> None:
    """Spoofed senders, offset clocks, corrupted, duplicated and held-back packets, a
    crash and a restart: the receivers' checks see what they see in process."""
    from cosim import config

    cfg = config.resolve(FAULTS)
    a = run_closed(with_transport(cfg, "inproc"))
    assert a.summary["packets"]["rejected_by_reason"].get("sender", 0) > 0
    assert_identical(a, run_closed(with_transport(cfg, "zenoh")))


def test_foreign_payloads_are_rejected_by_reason(short_paper: dict[str, Any]) -> None:
    """Garbage put on the run's keys by another session is counted by reason, never raised."""
    cfg = with_transport(short_paper, "zenoh")
    port = zsession.free_port()
    sim = Simulation(cfg, transport=lambda medium: ZenohTransport(
        medium, run_id="foreign-test", spec=zsession.SessionSpec(mode="peer", listen=(zsession.loopback(port),))))
    tr = sim.transport
    assert isinstance(tr, ZenohTransport)
    keys = zsession.Keys("foreign-test")
    matched: queue.SimpleQueue[bool] = queue.SimpleQueue()
    try:
        with zsession.open_session(zsession.SessionSpec(mode="peer", connect=(zsession.loopback(port),))) as z:
            pub = z.declare_publisher(keys.state(3))
            listener = pub.declare_matching_listener(lambda st: matched.put(st.matching))
            if not pub.matching_status:
                assert matched.get(timeout=10)  # the transport's subscriber is known here
            good = wire.encode_beacon((3.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0), tr.run)
            tag3 = tr._ch[3].seal  # the transport's own tags (its secret), to reach the checks behind them
            pub.put(b"\x00" * 5)                           # no tag at all: mac
            pub.put(good)                                  # well formed, without the run's tag: mac
            z.put(keys.state(4), tag3(good))               # the tag of another key: mac
            pub.put(tag3(b"\x00" * 5))                     # length
            pub.put(tag3(b"XX" + good[2:]))                # magic
            pub.put(tag3(good[:4] + wire.run_hash("other").to_bytes(8, "little") + good[12:]))  # run
            z.put(keys.state(4), tr._ch[4].seal(good))     # sender does not match the key
            z.put(keys.state("x"), tag3(good))             # not an agent id
            deadline = time.monotonic() + 10
            while len(tr._raw) < 8:
                tr._take(tr._q.get(timeout=max(0.01, deadline - time.monotonic())))
            rows = tr._decode(0, 1)
            listener.undeclare()
        want = {"mac": 3, "length": 1, "magic": 1, "run": 1, "origin": 1}
        # integrity at the wire; the spoofed sender is the receiver's medium's to catch, per receiver
        assert tr.medium.counters.foreign == want
        assert rows.shape[0] == 1 and rows[0, 0] == 3 and rows[0, wire.ORIGIN] == 4
        rec, _, _ = tr.medium.deliver(rows, tr._ids, tr.positions())
        assert rec.size == 0 and tr.medium.counters.rejected["sender"] >= 1
    finally:
        sim.close()


def test_a_beacon_that_never_comes_back_is_a_clear_error(short_paper: dict[str, Any]) -> None:
    cfg = with_transport(short_paper, "zenoh")
    sim = Simulation(cfg)
    tr = sim.transport
    assert isinstance(tr, ZenohTransport)
    try:
        assert tr.timeout_s == 10.0  # the README's "at most 10 s"
        tr.timeout_s = 0.2
        tr._pending[0, b"never"] = 1
        tr._n_pending += 1
        t = time.monotonic()
        with pytest.raises(TransportError, match="did not come back"):
            tr.before_tick(1)
        assert 0.2 <= time.monotonic() - t < 0.2 + 2.0  # waited its timeout, then gave up
    finally:
        sim.close()


def test_close_is_idempotent(short_paper: dict[str, Any]) -> None:
    sim = Simulation(with_transport(short_paper, "zenoh"))
    tr = sim.transport
    assert isinstance(tr, ZenohTransport)
    session = tr._session
    assert not session.is_closed()
    sim.close()
    assert session.is_closed()
    sim.close()  # a second close neither raises nor reopens
    assert session.is_closed()
