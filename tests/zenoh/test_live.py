"""Live view: a subscriber written only from the README's deployment section decodes a running deployment,
and ``cosim watch`` shows it."""

from __future__ import annotations

import hashlib
import hmac
import json
import queue
import re
import shlex
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from cosim import config
from cosim.deploy.launch import Deployment
from cosim.net import auth, zsession
from tests.zenoh import procs

DOCS = Path(__file__).resolve().parents[2] / "cosim" / "docs" / "wire.md"
_TYPES = {"u8": "B", "u16": "H", "u32": "I", "u64": "Q", "f64": "d", "u8[16]": "16s"}


def documented_rows(name: str) -> list[tuple[int, int, str, str, str]]:
    """(offset, size, type, field, unit) of each row of one table of the wire-format section."""
    text = DOCS.read_text()
    block = text.split(f"<!-- wire:{name} -->", 1)[1].split("\n\n", 1)[0]
    out = []
    for line in block.strip().splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        out.append((int(cells[0]), int(cells[1]), cells[2], cells[3], cells[4]))
    return out


def documented_layout(name: str) -> tuple[str, list[str]]:
    """The struct format and field names of one table of the wire-format section."""
    fmt, names, offset = "<", [], 0
    for off, size, typ, field, _ in documented_rows(name):
        assert off == offset, f"{name}: {field} at {off}, expected {offset}"
        assert struct.calcsize("<" + _TYPES[typ]) == size
        fmt += _TYPES[typ]
        names.append(field)
        offset += size
    return fmt, names


def documented_tag(secret: bytes, run_id: str, kind: str, key: str, body: bytes) -> bytes:
    """As the docs say: HMAC-SHA256 under HMAC-SHA256(secret, "cosim v2 " + run id) of the
    domain (kind, key expression, each followed by a zero byte) and the body; 16 bytes."""
    mac_key = hmac.digest(secret, b"cosim v2 " + run_id.encode(), "sha256")
    return hmac.digest(mac_key, kind.encode() + b"\0" + key.encode() + b"\0" + body, "sha256")[:16]


def documented_run_hash(run_id: str) -> int:
    """As the docs say: first 8 bytes of BLAKE2b (8-byte digest) of the run id, little-endian."""
    return int.from_bytes(hashlib.blake2b(run_id.encode(), digest_size=8).digest(), "little")


def test_the_documented_tables_are_the_wire_format() -> None:
    from cosim.net import wire, wire_layout

    for name, st in (("beacon", wire.BEACON), ("beacon3d", wire.BEACON_3D), ("batch", wire.BATCH),
                     ("aggregate", wire.AGGREGATE)):
        assert documented_rows(name) == wire_layout.describe(name)  # the docs' tables are wire_layout.describe()'s
        fmt = documented_layout(name)[0]
        size = st.size + (wire.TAG_SIZE if name.startswith("beacon") else 0)  # a beacon message ends with its tag
        assert struct.calcsize(fmt) == size
        raw = bytes(k % 256 for k in range(size))
        assert struct.Struct(fmt).unpack(raw)[:len(st.unpack(raw[:st.size]))] == st.unpack(raw[:st.size])
    text = DOCS.read_text()
    assert re.search(r"magic `0x5A43`", text) and re.search(r"version `2`", text)


def test_a_subscriber_from_the_docs_decodes_live_states(tmp_path: Path) -> None:
    fmt, names = documented_layout("beacon")
    cfg = config.resolve({}, ["sim.duration=0.6"])
    dt = cfg["sim"]["dt"]
    start = cfg["scenario"]["positions"]
    q: queue.SimpleQueue[zsession.Item] = queue.SimpleQueue()
    with Deployment(cfg, 2, log_dir=tmp_path) as dep:
        with zsession.open_session(zsession.SessionSpec(mode="client", connect=(dep.endpoint,))) as z:
            sub = z.declare_subscriber(f"cosim/{dep.run_id}/**", zsession.queue_handler(q, "any"))
            res = dep.run()
            sub.undeclare()
    assert res.summary["complete"]
    run = documented_run_hash(dep.run_id)
    seen: dict[int, list[dict[str, float]]] = {}
    while not q.empty():
        _, key, payload, _ = q.get()
        parts = key.split("/")
        if len(parts) != 5 or parts[2] != "agents" or parts[4] != "state":
            continue
        assert len(payload) == struct.calcsize(fmt)
        rec = dict(zip(names, struct.unpack(fmt, payload), strict=True))
        assert rec["tag"] == documented_tag(dep.secret, dep.run_id, "state", key, payload[:-16])
        assert (rec["magic"], rec["version"], rec["kind"], rec["run"]) == (0x5A43, 2, 1, run)
        assert rec["sender"] == int(parts[3])
        assert rec["t_send"] == rec["tick"] * dt
        seen.setdefault(rec["sender"], []).append(rec)
    assert sorted(seen) == list(range(10))
    for agent, recs in seen.items():
        assert len(recs) >= 3  # a state every 0.1 s of simulated time
        ticks = [r["tick"] for r in recs]
        assert ticks == sorted(ticks)
        x0, y0 = start[agent]
        assert all(abs(r["x"] - x0) < 50 and abs(r["y"] - y0) < 50 for r in recs)


def test_statuses_count_what_was_delivered(tmp_path: Path) -> None:
    """Each process's status counts what its agents took as delivered (it said 0: the medium
    keeps no such count), and its last one, sent with its results, the counters of the results."""
    from cosim.cli.watch import View

    cfg = config.resolve({}, ["sim.duration=0.6"])
    q: queue.SimpleQueue[zsession.Item] = queue.SimpleQueue()
    with Deployment(cfg, 2, log_dir=tmp_path) as dep:
        view = View(dep.run_id, dep.secret)
        with zsession.open_session(zsession.SessionSpec(mode="client", connect=(dep.endpoint,))) as z:
            sub = z.declare_subscriber(view.keys.status("*"), zsession.queue_handler(q, "status"))
            res = dep.run()
            while not view.done:  # the coordinator's last status comes after every process's
                view.feed(q.get(timeout=60))
            sub.undeclare()
    assert res.summary["complete"] and view.rejected == {}
    statuses = [view.status[str(p)] for p in (0, 5)]
    for st in statuses:
        assert st["tick"] == round(res.summary["sim_time_s"] / cfg["sim"]["dt"])
        assert st["packets"]["delivered"] == sum(a["received"] for a in st["agents"]) > 0
    for k in ("sent", "delivered", "lost", "late", "rejected", "in_flight"):
        assert sum(st["packets"][k] for st in statuses) == res.summary["packets"][k], k


#: how many times the start of a ``cosim`` process, as measured (the deploy's, to its first
#: line), a later wait of a test may take: a bound for a broken run only, that grows with
#: the machine's load as what it bounds does
SLACK = 30.0
#: a plain line of ``cosim watch``: one process's counters
PROC_LINE = re.compile(r"proc (?P<proc>\d+)  tick (?P<tick>\d+)  sent (?P<sent>\d+)  delivered (?P<delivered>\d+)"
                       r"  lost (?P<lost>\d+)  late (?P<late>\d+)  rejected (?P<rejected>\d+)  ")
COUNTERS = ("sent", "delivered", "lost", "late", "rejected")


def test_cosim_watch_shows_a_running_deployment(tmp_path: Path) -> None:
    """As a user does it: ``cosim deploy --secret-out`` prints the ``cosim watch`` line; pasted,
    its stdout a pipe, the watcher prints each process's counters as the run goes on (delivered
    packets counted); interrupted, the run ends, the watcher prints the table, and its last
    lines add up to the summary's counters. Every wait is on a line the deploy or the watcher
    prints (no sleep, no fixed timeout): what bounds them is :data:`SLACK` times the deploy's
    own start, measured."""
    secret, out = tmp_path / "run.secret", tmp_path / "run"
    t0 = time.monotonic()
    dep = subprocess.Popen([*procs.COSIM, "deploy", "-P", "2", "--set", "scenario.positions=[[0, 0], [60, 0], "
                            "[0, 60], [60, 60]]", "--set", "sim.duration=600", "--secret-out", str(secret),
                            "--out", str(out), "--no-figures", "--quiet"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    started: list[subprocess.Popen[str]] = [dep]
    try:
        err = procs.Lines(dep.stderr)
        line = err.until(lambda x: x.startswith("watch it with: cosim watch "))  # at its start; or it ends
        bound = max(60.0, SLACK * (time.monotonic() - t0))
        argv = shlex.split(line.removeprefix("watch it with: "))
        assert argv[-2:] == ["--secret-file", str(secret)] and secret.stat().st_mode & 0o777 == 0o600
        watch = subprocess.Popen([*procs.COSIM, *argv[1:], "--idle-timeout", f"{bound:g}"],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        started.append(watch)
        wout, werr = procs.Lines(watch.stdout), procs.Lines(watch.stderr)
        seen: dict[str, int] = {}

        def delivering(x: str) -> bool:
            if m := PROC_LINE.match(x):
                seen[m["proc"]] = int(m["delivered"])
            return sorted(seen) == ["0", "2"] and min(seen.values()) > 0

        wout.until(delivering, bound)  # the run goes on, watched: now it may end
        dep.send_signal(signal.SIGINT)
        assert watch.wait(timeout=bound) == 0, werr.rest()
        assert dep.wait(timeout=bound) == 130, err.rest()
    finally:
        left = [k for p in started for k in procs.descendants(p.pid)]
        procs.kill_started(started)
        procs.kill_all(left)
    text = wout.rest()
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and s["incomplete_reason"] == "interrupted (SIGINT)"
    last = {m["proc"]: m for m in map(PROC_LINE.match, text) if m}
    assert sorted(last) == ["0", "2"]
    for k in COUNTERS:  # each process's last status goes with its results
        assert sum(int(m[k]) for m in last.values()) == s["packets"][k], k
    shown = "\n".join(text)
    assert f"cosim/{argv[2]}" in shown and "DONE" in shown and "packets per process" in shown and "r_hat" in shown
    assert "…" not in shown  # no column cut
    assert "UNVERIFIED" not in shown + "\n".join(werr.rest())


class FakeRun:
    """A zenoh router on loopback whose test publishes a run's statuses itself, sealed with
    the run's secret (in ``secret_file``): what ``cosim watch`` sees of a coordinator and
    its processes, in the order the test chooses."""

    def __init__(self, folder: Path, run_id: str = "fake") -> None:
        self.run_id = run_id
        self.endpoint = zsession.loopback(zsession.free_port())
        self.keys = zsession.Keys(run_id)
        secret = auth.new_secret()
        self.secret_file = auth.write_secret_file(folder / "secret", secret)
        self.auth = auth.RunAuth(secret, run_id)
        self.z = zsession.open_session(zsession.SessionSpec(mode="router", listen=(self.endpoint,)))
        self.pubs: dict[str, Any] = {}

    def watch(self, *flags: str) -> subprocess.Popen[str]:
        """``cosim watch`` of the run (its stdout and stderr pipes), once it is subscribed."""
        matched: queue.SimpleQueue[bool] = queue.SimpleQueue()
        probe = self._pub("coordinator")
        listener = probe.declare_matching_listener(lambda s: matched.put(s.matching))
        w = subprocess.Popen([*procs.COSIM, "watch", self.run_id, "--connect", self.endpoint, "--secret-file",
                              str(self.secret_file), "--idle-timeout", "60", *flags],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        while not probe.matching_status.matching:  # its subscription has reached the router
            assert matched.get(timeout=120) is not None
        listener.undeclare()
        return w

    def _pub(self, who: str) -> Any:
        if who not in self.pubs:
            self.pubs[who] = self.z.declare_publisher(self.keys.status(who))
        return self.pubs[who]

    def coordinator(self, live: list[int], done: bool = False) -> None:
        self._put("coordinator", {"type": "status", "proc": "coordinator", "session": "c" * 16, "beat": 1 + done,
                                  "window": 10, "windows": 100, "tick": 10, "total_ticks": 100, "dt": 0.001,
                                  "live": live, "lost": [], "done": done})

    def process(self, proc: int, agents: list[int], delivered: int) -> None:
        self._put(str(proc), {
            "type": "status", "proc": proc, "instance": "a" * 16, "beat": 1, "tick": 10, "t": 0.01,
            "total_ticks": 100, "in_flight": 0, "sync": {"windows": 10, "wait_s": 0.0},
            "agents": [{"id": a, "x": 0.0, "y": 0.0, "vx": 0.0, "vy": 0.0, "links": []} for a in agents],
            "packets": {"sent": delivered + 2, "delivered": delivered, "lost": 2, "late": 0, "rejected": 0}})

    def _put(self, who: str, msg: dict[str, Any]) -> None:
        from cosim.deploy import protocol as P

        self._pub(who).put(P.seal_msg(self.auth.channel("status", self.keys.status(who)), msg))

    def close(self) -> None:
        for pub in self.pubs.values():
            pub.undeclare()
        self.z.close()


def test_watch_once_waits_for_every_live_process(tmp_path: Path) -> None:
    """``--once`` prints once every process the coordinator says is live has reported
    (it printed as soon as one had)."""
    run = FakeRun(tmp_path)
    try:
        w = run.watch("--once")
        err = procs.Lines(w.stderr)
        run.coordinator(live=[0, 5])
        run.process(5, [5, 6], delivered=55)
        err.until(lambda line: "waiting for process(es) 0 to report" in line)
        run.process(0, [0, 1], delivered=11)
        out = procs.Lines(w.stdout).rest()
        assert w.wait() == 0, err.rest()
    finally:
        run.close()
    rows = [line.split() for line in out if line.startswith("│")]
    assert [r[1] for r in rows if len(r) == 19] == ["0", "5"], out  # the packets per process: both


def test_watch_prints_plain_lines_to_a_pipe(tmp_path: Path) -> None:
    """With its stdout a pipe, ``cosim watch`` prints each status as a line as it comes (it
    printed nothing while the run went on), and the table at the end."""
    run = FakeRun(tmp_path)
    try:
        w = run.watch()
        out = procs.Lines(w.stdout)
        run.coordinator(live=[0, 5])
        run.process(0, [0, 1], delivered=11)
        out.until(lambda line: line.startswith("proc 0  tick 10  sent 13  delivered 11  lost 2"))
        run.process(5, [5, 6], delivered=55)
        out.until(lambda line: line.startswith("proc 5  tick 10  sent 57  delivered 55  lost 2"))
        run.coordinator(live=[0, 5], done=True)
        out.until(lambda line: line.endswith("live [0, 5]  DONE"))
        text = "\n".join(out.rest())
        assert w.wait() == 0
    finally:
        run.close()
    assert "packets per process" in text and "r_hat (m)" in text and "…" not in text, text  # no column cut
    assert "\x1b[" not in text  # plain: no terminal codes


def _watch_for(endpoint: str, idle_s: float) -> tuple[subprocess.CompletedProcess[str], float]:
    t = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "cosim", "watch", "nobody", "--idle-timeout", f"{idle_s:g}",
                        "--connect", endpoint], capture_output=True, text=True, timeout=120)
    return p, time.monotonic() - t


#: what ``cosim watch`` may take beyond its --idle-timeout: the interpreter's start and imports, s
#: (seconds on a loaded 2-core machine; the wait it guards against was 30 s)
WATCH_START_S = 10.0


def test_watch_gives_up_after_its_idle_timeout_with_no_router() -> None:
    """Nothing listens at the endpoint: reaching it is part of the wait (it used to take
    zenoh's 30 s connect timeout whatever --idle-timeout said)."""
    endpoint = zsession.loopback(zsession.free_port())
    p, took = _watch_for(endpoint, 3.0)
    assert p.returncode != 0 and endpoint in procs.words(p.stderr), p.stderr
    assert took <= 3.0 + WATCH_START_S, took


def test_watch_gives_up_after_its_idle_timeout_with_a_silent_router() -> None:
    endpoint = zsession.loopback(zsession.free_port())
    with zsession.open_session(zsession.SessionSpec(mode="router", listen=(endpoint,))):
        p, took = _watch_for(endpoint, 3.0)
    assert p.returncode == 1 and "nothing from run 'nobody' for 3 s" in p.stderr, p.stderr
    assert 3.0 <= took <= 3.0 + WATCH_START_S, took


def test_watch_refuses_a_non_positive_idle_timeout() -> None:
    p, _ = _watch_for(zsession.loopback(zsession.free_port()), 0.0)
    assert p.returncode == 2 and "--idle-timeout must be a finite number > 0, got 0.0" in p.stderr, p.stderr
