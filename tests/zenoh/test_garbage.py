"""An external process publishing garbage into a running deployment's key space
(``cosim/<run_id>/**``): malformed bytes, forged and altered messages, and real
messages replayed as they were: the results are those of a clean run with the same
seed, apart from the rejection counters, and every rejection has a reason."""

from __future__ import annotations

import json
import random
import struct
from pathlib import Path

import numpy as np

from cosim import config
from cosim.deploy import protocol as P
from cosim.deploy.launch import Deployment
from cosim.net import auth, wire, zsession
from cosim.sim.kernel import Simulation
from tests.zenoh.zhelpers import Outsider, assert_identical


class Garbage(Outsider):
    """A zenoh client of the deployment's router that, once the first batch is seen,
    keeps publishing malformed and forged messages on every key of the run."""

    def __init__(self, endpoint: str, run_id: str, procs: list[int], n_agents: int) -> None:
        k = zsession.Keys(run_id)
        super().__init__(endpoint, run_id, listen=(k.win("*"),))
        self.procs, self.n = procs, n_agents
        self.rounds = 0
        self.started = False
        self.mine: set[bytes] = set()
        self.rng = random.Random(7)
        self.own = auth.RunAuth(auth.new_secret(), run_id)  # not the run's secret
        self.seen: dict[str, list[bytes]] = {}  # the real batches, by key

    def _put(self, key: str, payload: bytes) -> None:
        if len(self.mine) > 10000:
            self.mine.clear()
        self.mine.add(payload)  # its own puts come back to its subscribers
        self.put(key, payload)

    def react(self, key: str, payload: bytes) -> None:
        if payload in self.mine:
            return
        self.started = True
        self._forge_from_batch(key, payload)

    def act(self) -> None:
        if self.started:
            self._round()

    def _round(self) -> None:
        """Malformed bytes and forged frames on every key."""
        k, r = self.keys, self.rng
        junk = bytes(r.getrandbits(8) for _ in range(100))
        for key in [k.ctl, *(k.win(p) for p in self.procs), *(k.hello(p) for p in self.procs),
                    *(k.status(p) for p in self.procs), *(k.result(p) for p in self.procs),
                    *(k.state(a) for a in range(self.n))]:
            self._put(key, junk)
            self._put(key, junk[:5])
        rows = np.zeros((1, wire.ROW_WIDTH))
        rows[0, :4] = [1, 0, 0, 0.0]
        p0, p1 = self.procs[0], self.procs[1]
        self._put(k.win(p0), wire.encode_batch(rows, self.run ^ 1, p0, 0, 0, 1))  # another run
        self._put(k.win(p0), wire.encode_batch(rows, self.run, p1, 0, 0, 1))  # another process's key
        self._put(k.win(p0), wire.encode_batch(rows, self.run, p0, 10**6, 10**6, 10**6 + 1))  # far future
        self._put(k.state(0), wire.encode_beacon(tuple(rows[0]), self.run ^ 1))
        for msg in ({"type": "abort", "reason": "forged"}, {"type": "stop", "window": 0},
                    {"type": "lost", "proc": p0}, {"type": "lost", "proc": p1}, {"type": "hold"}):
            self._put(k.ctl, P.dumps(msg))
        self._put(k.hello(p0), P.dumps({"type": "error", "proc": p0, "message": "forged"}))
        self._put(k.status(p1), P.dumps({"type": "status", "proc": p1, "tick": 10**9}))
        # well formed, tagged under a secret of its own
        self._put(k.result(p0), P.pack_result(self.own.channel("result", k.result(p0)), {
            "type": "result", "proc": p0, "instance": "0" * 16, "agents": [p0], "complete": True, "end_tick": 1,
            "wall_s": 0.0, "sim_wall_s": 0.0, "summary": {}, "in_flight": 0, "sync": {}}, {"t": np.zeros(1)}))
        self._put(k.ctl, P.seal_msg(self.own.channel("ctl", k.ctl), {"type": "abort", "reason": "forged",
                                                                     "session": "s", "seq": 1, "to": []}))
        self.rounds += 1

    def _forge_from_batch(self, key: str, batch: bytes) -> None:
        """A real batch republished for the next window with an origin its process does
        not host, a byte-flipped copy for the same window, and a real one of three
        windows before, replayed as it was."""
        if len(batch) < wire.HEADER_SIZE + wire.ENTRY_SIZE:
            return
        h = list(wire.BATCH.unpack_from(batch))
        entries = bytearray(batch[wire.HEADER_SIZE:])
        other = next(a for a in range(self.n) if a not in self._hosted(h[4]))
        struct.pack_into("<I", entries, wire.BEACON.size, other)
        span = h[8] - h[7]
        nxt = [*h[:6], h[6] + 1, h[8], h[8] + span, h[9]]
        self._put(key, wire.BATCH.pack(*nxt) + bytes(entries))
        self._put(key, wire.BATCH.pack(*h) + bytes(entries))
        old = self.seen.setdefault(key, [])
        old.append(batch)
        if len(old) > 3:
            self.z.put(key, old.pop(0))  # a replay of a real one, as it was

    def _hosted(self, p: int) -> range:
        i = self.procs.index(p)
        end = self.procs[i + 1] if i + 1 < len(self.procs) else self.n
        return range(p, end)


def test_garbage_in_the_key_space_changes_nothing_but_the_rejection_counters(tmp_path: Path) -> None:
    # long enough for the outsider's rounds (one every 20 ms of wall time) at a deployment's RTF of 5
    cfg = config.resolve({}, ["sim.duration=1.0", "deploy.timeout_s=20"])
    dep = Deployment(cfg, 2, log_dir=tmp_path / "logs")
    with dep:
        g = Garbage(dep.endpoint, dep.run_id, [a[0] for a in dep.assignment], dep.n).start()
        try:
            res = dep.run()
        finally:
            g.close()
    clean = Simulation(cfg).run()
    assert g.rounds > 10, g.rounds  # it really published while the run went on
    s = res.summary
    assert s["complete"] and s["deploy"]["lost_agents"] == [] and s["deploy"]["exit_codes"] == {"0": 0, "5": 0}
    assert_identical(clean, res, but_rejections=True)
    # every rejection counted by reason, the coordinator's and the agent processes': whatever
    # was made or altered by the outsider fails its tag (mac); a real batch replayed as it
    # was passes it and is then dropped as one for a window already decided (window)
    by_coord = s["deploy"]["rejected_by_coordinator"]
    assert "mac" in by_coord, by_coord
    rej = s["packets"]["foreign_by_reason"]
    assert {"mac", "window"} <= set(rej), rej
    assert set(rej) <= set(wire.REASONS) and set(by_coord) <= set(wire.REASONS)
    assert s["packets"]["foreign"] == sum(rej.values()) > clean.summary["packets"]["foreign"] == 0
    # the run's own packets still balance: garbage is counted apart from them
    pk = s["packets"]
    assert pk["sent"] + pk["duplicated"] == pk["delivered"] + pk["lost"] + pk["rejected"] + pk["in_flight"]
    assert json.dumps(s)  # the summary is still plain JSON
