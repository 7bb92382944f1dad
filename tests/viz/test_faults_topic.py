"""One rule for ``/faults``, in ``run.mcap`` and on the live server of ``cosim run --live``:
the channel is there exactly when the run has fault events (a crash fault acting within
the run), and in neither otherwise (no fault, a fault without events, a crash after the
horizon)."""

from __future__ import annotations

import argparse
import io
import json
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("foxglove", reason="needs the viz extra (foxglove-sdk)")
pytest.importorskip("websockets", reason="needs the viz extra (websockets)")
mcap_reader = pytest.importorskip("mcap.reader", reason="needs the viz extra (mcap)")

BASE = {"sim": {"duration": 0.05}}
CASES: dict[str, tuple[list[dict[str, Any]], bool]] = {  # [[faults]], whether the run has fault events
    "none": ([], False),
    "blackout": ([{"kind": "blackout", "agent": 3, "start": 0.01, "end": 0.03}], False),
    "crash": ([{"kind": "crash", "agent": 9, "start": 0.02, "restart": 0.04}], True),
    "crash_at_the_horizon": ([{"kind": "crash", "agent": 9, "start": 0.05}], False),
    "crash_in_the_last_tick": ([{"kind": "crash", "agent": 9, "start": 0.049}], True),
}


def advertised(args: argparse.Namespace, sim: Any) -> set[str]:
    """The topics the live server of ``cosim run --live`` advertises for ``sim``."""
    from rich.console import Console
    from websockets.sync.client import connect
    from websockets.typing import Subprotocol

    from cosim.cli import viz

    err = Console(file=io.StringIO())
    with viz.live_run(args, err, sim) as feed:
        assert feed is not None
        with connect(feed.server.url, subprotocols=[Subprotocol("foxglove.sdk.v1")], open_timeout=60) as ws:
            msg: dict[str, Any] = {}
            while msg.get("op") != "advertise":
                msg = json.loads(ws.recv(timeout=60))
    return {c["topic"] for c in msg["channels"]}


@pytest.mark.parametrize("case", CASES)
def test_faults_channel_in_the_recording_and_the_live_view(case: str, tmp_path: Path) -> None:
    from cosim import config
    from cosim.cli import viz
    from cosim.outputs.foxglove import has_fault_events
    from cosim.sim.kernel import Simulation

    faults, expected = CASES[case]
    cfg = config.resolve({**BASE, "faults": faults})
    assert has_fault_events(cfg) == expected
    sim = Simulation(cfg)
    args = argparse.Namespace(live=True, live_port=0, live_wait=0.0, mcap=True, animate=False, quiet=True)
    live = advertised(args, sim)
    result = sim.run()
    sim.close()
    assert bool(result.summary["faults"]["events"]) == expected  # the rule says what the run does
    (path,) = viz.write_files(tmp_path, args, None, result)
    with path.open("rb") as f:
        recorded = {c.topic for c in mcap_reader.make_reader(f).get_summary().channels.values()}
    assert {"/tf", "/scene", "/links", "/packets"} <= live and {"/tf", "/scene", "/links", "/packets"} <= recorded
    assert ("/faults" in live) == ("/faults" in recorded) == expected, (live, recorded)
