"""``cosim run --mcap`` and ``cosim export RUN --mcap``: run.mcap read back with the ``mcap``
reader holds the run's channels, Foxglove's schemas, one message per sample and the
values of timeseries.npz and summary.json."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cosim.cli import main
from cosim.outputs.run_folder import load_timeseries

pytest.importorskip("foxglove", reason="needs the viz extra (foxglove-sdk): pip install -e '.[viz]'")
mcap_reader = pytest.importorskip("mcap.reader", reason="needs the viz extra (mcap)")
mcap_pb = pytest.importorskip("mcap_protobuf.decoder", reason="needs the viz extra (mcap-protobuf-support)")

EXPECTED = {  # topic -> (message encoding, schema name, schema encoding)
    "/tf": ("protobuf", "foxglove.FrameTransforms", "protobuf"),
    "/scene": ("protobuf", "foxglove.SceneUpdate", "protobuf"),
    "/links": ("json", "cosim.Links", "jsonschema"),
    "/packets": ("json", "cosim.Packets", "jsonschema"),
    "/faults": ("json", "cosim.FaultEvent", "jsonschema"),
}


def read(path: Path) -> tuple[Any, dict[str, list[tuple[int, Any]]], dict[str, bytes]]:
    """The summary, every message decoded by topic as (log time, message), and the attachments."""
    by_topic: dict[str, list[tuple[int, Any]]] = {}
    with path.open("rb") as f:
        r = mcap_reader.make_reader(f, decoder_factories=[mcap_pb.DecoderFactory()])
        summary = r.get_summary()
        for _, channel, message in r.iter_messages():
            by_topic.setdefault(channel.topic, []).append((message.log_time, message))
        f.seek(0)
        for _, channel, message, decoded in r.iter_decoded_messages(topics=["/tf", "/scene"]):
            by_topic[channel.topic + "#decoded"] = [*by_topic.get(channel.topic + "#decoded", []),
                                                    (message.log_time, decoded)]
        attachments = {a.name: a.data for a in r.iter_attachments()}
    return summary, by_topic, attachments


def test_run_mcap_matches_the_time_series(viz_run: Path) -> None:
    path = viz_run / "run.mcap"
    ts = load_timeseries(viz_run / "timeseries.npz")
    s = json.loads((viz_run / "summary.json").read_text())
    summary, msgs, att = read(path)
    n = len(ts["t"])
    assert n == 101 and len(s["faults"]["events"]) == 2

    # channels and Foxglove's well-known schemas
    got = {c.topic: (c.message_encoding, summary.schemas[c.schema_id].name, summary.schemas[c.schema_id].encoding)
           for c in summary.channels.values()}
    assert got == EXPECTED
    counts = {summary.channels[cid].topic: k for cid, k in summary.statistics.channel_message_counts.items()}
    assert counts == {"/tf": n, "/scene": n, "/links": n, "/packets": 1, "/faults": 2}

    # timestamps are simulated time
    t_ns = [round(t * 1e9) for t in ts["t"].tolist()]
    for topic in ("/tf", "/scene", "/links"):
        assert [lt for lt, _ in msgs[topic]] == t_ns, topic

    # poses: /tf has every live agent's position, exactly
    bounds = np.searchsorted(ts["link_sample"], np.arange(n + 1))
    for k, (_, tf) in enumerate(msgs["/tf#decoded"]):
        ids = [int(x.child_frame_id.removeprefix("agent_")) for x in tf.transforms]
        assert ids == [a for a in range(10) if np.isfinite(ts["positions"][k, a]).all()]
        assert all(x.parent_frame_id == "world" for x in tf.transforms)
        xy = np.array([[x.translation.x, x.translation.y] for x in tf.transforms])
        np.testing.assert_array_equal(xy, ts["positions"][k, ids])
    # crashed agents are drawn grey: agent 9 is down at 0.45 s and up again at 0.8 s
    for t, down in ((0.45, True), (0.8, False)):
        k = int(np.argmin(abs(ts["t"] - t)))
        assert bool(ts["alive"][k, 9]) is (not down)
        scene = msgs["/scene#decoded"][k][1]
        agents = next(e for e in scene.entities if e.id == "agents")
        sphere = agents.spheres[[int(x.text) for x in agents.texts].index(9)]
        assert (sphere.color.r, sphere.color.g, sphere.color.b) == ((0.5, 0.5, 0.5) if down else (0.12, 0.47, 0.71))

    # links: every row of timeseries.npz, in order; the scene draws each as a half segment
    for k, (_, m) in enumerate(msgs["/links"]):
        body = json.loads(m.data)
        lo, hi = bounds[k], bounds[k + 1]
        assert body["t"] == ts["t"][k]
        rows = [[x["i"], x["j"], x["r_hat"], x["spacing"], x["outage_est"],
                 np.nan if x["outage_true"] is None else x["outage_true"]] for x in body["links"]]
        want = np.column_stack([ts["link_i"][lo:hi], ts["link_j"][lo:hi], ts["r_hat"][lo:hi], ts["spacing"][lo:hi],
                                ts["outage_est"][lo:hi], ts["outage_true"][lo:hi]])
        np.testing.assert_array_equal(np.array(rows, dtype=np.float64).reshape(-1, 6), want)
        lines = next(e for e in msgs["/scene#decoded"][k][1].entities if e.id == "links").lines
        assert sum(len(x.points) for x in lines) == 2 * (hi - lo)
    assert bounds[-1] == ts["link_i"].size

    # the packet counters and the fault events of summary.json
    (lt, m), = msgs["/packets"]
    body = json.loads(m.data)
    assert lt == round(s["sim_time_s"] * 1e9)
    assert {k: body[k] for k in s["packets"]} == s["packets"]
    events = [json.loads(m.data) for _, m in msgs["/faults"]]
    assert events == s["faults"]["events"]
    assert [e["event"] for e in events] == ["crash", "restart"]
    assert [lt for lt, _ in msgs["/faults"]] == [round(e["t"] * 1e9) for e in events]

    assert att["config.toml"].decode() == (viz_run / "config.toml").read_text()
    assert json.loads(att["summary.json"]) == s


def test_export_rewrites_the_same_recording(viz_run: Path, tmp_path: Path) -> None:
    """``cosim export RUN --mcap`` on the run folder gives the messages of ``cosim run --mcap``,
    atomically (no temporary file left)."""
    d = tmp_path / "copy"
    shutil.copytree(viz_run, d)
    (d / "run.mcap").unlink()
    assert main(["export", str(d), "--mcap", "--quiet"]) == 0
    _, a, att_a = read(viz_run / "run.mcap")
    _, b, att_b = read(d / "run.mcap")
    assert a.keys() == b.keys()
    for topic in a:
        if not topic.endswith("#decoded"):
            assert [(lt, m.data) for lt, m in a[topic]] == [(lt, m.data) for lt, m in b[topic]], topic
    assert att_a == att_b
    from cosim.outputs.outdir import (
        LOCK_NAME,  # the run's lock file stays (see cosim.outputs.outdir); no .tmp is left
    )

    assert sorted(p.name for p in d.iterdir() if p.name.startswith(".") and p.name != LOCK_NAME) == []


def test_the_recording_of_a_team_in_space_has_the_altitudes(space_run: Path, tmp_path: Path) -> None:
    """Poses, spheres and labels at the drones' positions in space (z their altitude), links
    between them; ``cosim export RUN --mcap`` of the run folder writes the same messages."""
    ts = load_timeseries(space_run / "timeseries.npz")
    pos = ts["positions"]
    assert pos.shape == (101, 5, 3) and np.ptp(pos[:, :, 2]) > 5
    _, msgs, _ = read(space_run / "run.mcap")
    assert len(msgs["/tf#decoded"]) == 101
    for k, (_, tf) in enumerate(msgs["/tf#decoded"]):
        xyz = np.array([[x.translation.x, x.translation.y, x.translation.z] for x in tf.transforms])
        np.testing.assert_array_equal(xyz, pos[k])
        agents = next(e for e in msgs["/scene#decoded"][k][1].entities if e.id == "agents")
        assert [s.pose.position.z for s in agents.spheres] == pos[k, :, 2].tolist()
        assert [x.pose.position.z for x in agents.texts] == (pos[k, :, 2] + 6.0).tolist()
    lines = next(e for e in msgs["/scene#decoded"][-1][1].entities if e.id == "links").lines
    zs = {round(p.z, 6) for x in lines for p in x.points}
    assert len(zs) > 2 and min(zs) >= pos[-1, :, 2].min() - 1e-5  # the links are drawn in space
    d = tmp_path / "copy"
    shutil.copytree(space_run, d)
    (d / "run.mcap").unlink()
    assert main(["export", str(d), "--mcap", "--quiet"]) == 0
    _, again, _ = read(d / "run.mcap")
    for topic in ("/tf", "/scene", "/links"):
        assert [(lt, m.data) for lt, m in msgs[topic]] == [(lt, m.data) for lt, m in again[topic]], topic
