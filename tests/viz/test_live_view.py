"""``--live``: a Foxglove WebSocket client subscribed to a running ``cosim run`` (and ``cosim
deploy``) receives poses and links equal to the run's time series at the same simulated time,
also of a team in space (the poses' z its altitude)."""

from __future__ import annotations

import base64
import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cosim.outputs.live import Throttle, chain
from cosim.outputs.run_folder import load_timeseries
from tests.viz.vhelpers import CRASH, SPACE


def test_throttle_caps_rate_and_cost() -> None:
    """At most max_hz actions per second of wall time, and none while their cost exceeds the
    budget of the cost clock (the thread's CPU time), however the two clocks run."""
    wall, cpu = [0.0], [0.0]
    th = Throttle(max_hz=8, budget=0.05, clock=lambda: wall[0], cost=lambda: cpu[0])
    allowed = []
    for k in range(1024):  # 8 s in steps of 1/128 s (exact in binary); each action costs 1/1024 s: rate-bound
        wall[0] = cpu[0] = k / 128
        if th.due():
            allowed.append(wall[0])
            with th.charge():
                cpu[0] += 1 / 1024
    assert len(allowed) == 64 and np.all(np.diff(allowed) == 0.125)

    wall[0] = cpu[0] = 0.0
    th = Throttle(max_hz=1000, budget=0.05, clock=lambda: wall[0], cost=lambda: cpu[0])
    n = 0
    for k in range(1, 10001):  # wall runs 4 times as fast as the thread's CPU (a loaded machine)
        wall[0], cpu[0] = 4 * k / 1024, k / 1024 + th.used
        if th.due():
            n += 1
            with th.charge():
                cpu[0] += 1 / 128  # each action costs 1/128 s of CPU
            assert th.used <= 0.05 * cpu[0] + 1 / 128
    total = 10000 / 1024 + th.used
    assert th.used <= 0.05 * total + 1 / 128 and n >= int(0.05 * total * 128) - 1
    assert "published" in th.report() and n == th.allowed
    with pytest.raises(ValueError, match="budget"):
        Throttle(budget=0.0)


def test_chain_calls_each_callback() -> None:
    seen: list[tuple[str, int]] = []
    assert chain(None, None) is None
    one = chain(None, lambda t, n, w: seen.append(("a", t)))
    assert one is not None
    one(1, 2, 0.0)
    both = chain(lambda t, n, w: seen.append(("a", t)), lambda t, n, w: seen.append(("b", t)))
    assert both is not None
    both(3, 4, 0.0)
    assert seen == [("a", 1), ("a", 3), ("b", 3)]


def test_run_feed_always_publishes_the_last_sample() -> None:
    """However fast the run and whatever the throttle holds back, the sample of the run's
    last tick is published (a viewer ends on the run's final state), once."""
    from types import SimpleNamespace

    from cosim.outputs.live import RunFeed

    published: list[float] = []
    rec = SimpleNamespace(t=[], pos=[], alive=[], last_rows=lambda: np.zeros((0, 6)))
    sim = SimpleNamespace(recorder=rec, fault_log=SimpleNamespace(events=[]), packets=dict)
    server = SimpleNamespace(topics=SimpleNamespace(has_sinks=lambda: True),
                             publish=lambda sample, packets, events: published.append(sample.t))
    wall = [0.0]
    feed = RunFeed(server, sim, Throttle(max_hz=1, clock=lambda: wall[0], cost=lambda: 0.0))  # type: ignore[arg-type]
    for tick in (250, 500, 750, 1000):  # the whole run within one wall second: rate-bound
        rec.t.append(tick / 1000)
        rec.pos.append(np.zeros((2, 2)))
        rec.alive.append(np.ones(2, dtype=bool))
        feed(tick, 1000, 0.0)
    feed(1000, 1000, 0.0)  # the same sample again: not published twice
    assert published == [0.25, 1.0]
    assert (feed.throttle.allowed, feed.throttle.skipped) == (2, 2)


@pytest.mark.parametrize("offer", [["foxglove.websocket.v1"], ["foxglove.sdk.v1"],
                                   ["foxglove.websocket.v1", "foxglove.sdk.v1"]])
def test_live_server_takes_what_foxglove_clients_offer(offer: list[str]) -> None:
    """A client offering the ws-protocol name (foxglove.websocket.v1, as older Foxglove apps
    and the ws-protocol clients do), foxglove-sdk's, or both, connects with a name it
    offered, gets the server's info and the advertise of its channels, receives the
    messages of a channel it subscribed to, and sees the connection closed with the
    server; a client offering neither is refused (HTTP 400)."""
    pytest.importorskip("foxglove", reason="needs the viz extra (foxglove-sdk)")
    pytest.importorskip("websockets", reason="needs the viz extra (websockets)")
    from websockets.exceptions import ConnectionClosed, InvalidStatus
    from websockets.sync.client import connect
    from websockets.typing import Subprotocol

    from cosim.outputs.foxglove import Sample
    from cosim.outputs.live import LiveServer

    with LiveServer(0) as server, connect(server.url, subprotocols=[Subprotocol(p) for p in offer],
                                          open_timeout=60) as ws:
        assert ws.subprotocol == ("foxglove.sdk.v1" if "foxglove.sdk.v1" in offer else offer[0])
        info, adv = (json.loads(ws.recv(timeout=60)) for _ in range(2))
        assert (info["op"], adv["op"]) == ("serverInfo", "advertise")
        channels = {c["topic"]: c for c in adv["channels"]}
        assert {"/tf", "/scene", "/links", "/packets"} <= set(channels)
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": channels["/tf"]["id"]}]}))
        assert server.wait_for_viewer(60)
        server.publish(Sample(0.5, np.array([[1.0, 2.0], [3.0, 4.0]]), np.ones(2, dtype=bool), np.zeros((0, 6))))
        frame = ws.recv(timeout=60)
        while not isinstance(frame, bytes) or frame[:1] != b"\x01":  # message data, after any time frame
            frame = ws.recv(timeout=60)
        assert frame[1:5] == (7).to_bytes(4, "little") and int.from_bytes(frame[5:13], "little") == 500_000_000
        with pytest.raises(InvalidStatus, match="400"):
            connect(server.url, subprotocols=[Subprotocol("other.v1")], open_timeout=60).close()
        server.close()
        with pytest.raises(ConnectionClosed):
            while True:
                ws.recv(timeout=60)


def _follow(argv: list[str], out: Path) -> list[tuple[dict[str, Any], int, bytes]]:
    """Start ``cosim ARGV --live --live-wait 300 --out OUT``, read the URL it prints, follow it
    to the end with :func:`cosim.outputs.live.watch`; the messages received."""
    from cosim.outputs.live import watch

    proc = subprocess.Popen([sys.executable, "-m", "cosim", *argv, "--live", "--live-wait", "300",
                             "--no-figures", "--out", str(out)], stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stderr is not None
        url = None
        for line in proc.stderr:  # the URL is printed before the run waits for a viewer
            m = re.search(r"live view on (ws://127\.0\.0\.1:\d+)", line)
            if m:
                url = m.group(1)
                break
        assert url is not None, "no live view URL printed"
        got = list(watch(url, timeout=120))
        assert proc.wait(timeout=600) == 0, proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if proc.stderr is not None:
            proc.stderr.close()
    return got


def _check(got: list[tuple[dict[str, Any], int, bytes]], ts: dict[str, Any], min_samples: int,
           samples_only: bool = False) -> int:
    """Every /tf and /links message equals the time series' sample of its log time (with
    ``samples_only``, every one whose log time is a sample's); the count of samples seen."""
    from mcap.records import Schema
    from mcap_protobuf.decoder import DecoderFactory

    t_ns = {round(t * 1e9): k for k, t in enumerate(ts["t"].tolist())}
    bounds = np.searchsorted(ts["link_sample"], np.arange(len(ts["t"]) + 1))
    tf = [(c, lt, p) for c, lt, p in got if c["topic"] == "/tf" and (lt in t_ns or not samples_only)]
    links = [(c, lt, p) for c, lt, p in got if c["topic"] == "/links" and (lt in t_ns or not samples_only)]
    assert len(tf) >= min_samples and len(links) >= min_samples, (len(tf), len(links))
    c = tf[0][0]
    assert (c["encoding"], c["schemaName"], c["schemaEncoding"]) == ("protobuf", "foxglove.FrameTransforms", "protobuf")
    decode = DecoderFactory().decoder_for("protobuf", Schema(id=1, name=c["schemaName"], encoding="protobuf",
                                                             data=base64.b64decode(c["schema"])))
    assert decode is not None
    times = [lt for _, lt, _ in tf]
    assert times == sorted(times) and len(set(times)) == len(times)
    for _, lt, payload in tf:
        k = t_ns[lt]  # a sample of the run at exactly this simulated time
        msg = decode(payload)
        ids = [int(x.child_frame_id.removeprefix("agent_")) for x in msg.transforms]
        assert ids == [a for a in range(ts["positions"].shape[1]) if np.isfinite(ts["positions"][k, a]).all()]
        xyz = np.array([[x.translation.x, x.translation.y, x.translation.z] for x in msg.transforms])
        dims = ts["positions"].shape[2]
        np.testing.assert_array_equal(xyz[:, :dims], ts["positions"][k, ids])
        assert dims == 3 or not xyz[:, 2].any()  # a planar run at z = 0
    for _, lt, payload in links:
        k = t_ns[lt]
        body = json.loads(payload)
        lo, hi = bounds[k], bounds[k + 1]
        got_rows = sorted((x["i"], x["j"], x["r_hat"], x["outage_est"]) for x in body["links"])
        want = sorted(zip(ts["link_i"][lo:hi].tolist(), ts["link_j"][lo:hi].tolist(), ts["r_hat"][lo:hi].tolist(),
                          ts["outage_est"][lo:hi].tolist(), strict=True))
        assert got_rows == want
    return len(tf)


def test_live_run_serves_the_run(tmp_path: Path) -> None:
    pytest.importorskip("foxglove", reason="needs the viz extra (foxglove-sdk)")
    pytest.importorskip("websockets", reason="needs the viz extra (websockets)")
    pytest.importorskip("mcap_protobuf", reason="needs the viz extra (mcap-protobuf-support)")
    cfg = tmp_path / "crash.toml"
    cfg.write_text(CRASH)
    got = _follow(["run", str(cfg), "--quiet"], tmp_path / "run")
    ts = load_timeseries(tmp_path / "run" / "timeseries.npz")
    _check(got, ts, min_samples=2)
    topics = {c["topic"] for c, _, _ in got}
    assert {"/tf", "/scene", "/links", "/packets"} <= topics
    packets = [json.loads(p) for c, _, p in got if c["topic"] == "/packets"]
    assert all(p["sent"] > 0 for p in packets) and packets == sorted(packets, key=lambda p: p["sent"])
    _balanced(packets)


def _balanced(packets: list[dict[str, Any]]) -> None:
    """The counters of the /packets messages are the summary's: they balance, and what was
    delivered is what the agents took (it said 0)."""
    assert packets
    for p in packets:
        assert p["sent"] + p["duplicated"] == p["delivered"] + p["lost"] + p["rejected"] + p["in_flight"], p
        assert p["delivered"] > 0 or p["sent"] == 0, p


def test_live_deploy_serves_the_statuses(tmp_path: Path) -> None:
    """``cosim deploy -P 2 --live``: the coordinator's statuses (every 0.1 s simulated)
    become samples equal to the deployment's time series at those times."""
    pytest.importorskip("foxglove", reason="needs the viz extra (foxglove-sdk)")
    pytest.importorskip("websockets", reason="needs the viz extra (websockets)")
    pytest.importorskip("mcap_protobuf", reason="needs the viz extra (mcap-protobuf-support)")
    got = _follow(["deploy", "-P", "2", "--set", "sim.duration=1.0", "--quiet"], tmp_path / "dep")
    ts = load_timeseries(tmp_path / "dep" / "timeseries.npz")
    # statuses every 100 ticks (the state after ticks 0, 100, ...: samples of the run) and a
    # heartbeat after a second of wall time without one (at any tick: not compared)
    n = _check(got, ts, min_samples=1, samples_only=True)
    assert 1 <= n <= 10
    _balanced([json.loads(p) for c, _, p in got if c["topic"] == "/packets"])


@pytest.mark.parametrize("command", [["run"], ["deploy", "-P", "2"]])
def test_live_view_of_a_team_in_space(command: list[str], tmp_path: Path) -> None:
    """``cosim run --live`` and ``cosim deploy --live`` of a team in space: every pose is the
    agent's position in space (x, y and the altitude z) at its sample."""
    pytest.importorskip("foxglove", reason="needs the viz extra (foxglove-sdk)")
    pytest.importorskip("websockets", reason="needs the viz extra (websockets)")
    pytest.importorskip("mcap_protobuf", reason="needs the viz extra (mcap-protobuf-support)")
    cfg = tmp_path / "space.toml"
    cfg.write_text(SPACE)
    got = _follow([command[0], str(cfg), *command[1:], "--quiet"], tmp_path / "out")
    ts = load_timeseries(tmp_path / "out" / "timeseries.npz")
    assert ts["positions"].shape[2] == 3 and np.ptp(ts["positions"][0, :, 2]) > 5  # the drones' altitudes differ
    _check(got, ts, min_samples=1, samples_only=command[0] == "deploy")
