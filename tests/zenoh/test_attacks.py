"""Attacks by an outsider who knows a run's id (it is in every key, ``cosim/<run_id>/**``)
and can reach its router, but not the run's secret: each one is now harmless. An
attacked run gives the results of the clean run, bit for bit, apart from the
counters of what was rejected (and these name the reason, ``mac`` for a message
whose tag does not check). A process that holds the secret but claims agents
another process hosts is rejected."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from cosim import config
from cosim.deploy import protocol as P
from cosim.deploy.launch import Deployment
from cosim.net import wire, zsession
from cosim.sim.kernel import Simulation
from tests.zenoh.zhelpers import Outsider, assert_identical, secret_file, with_transport

_WIN = ["sim.duration=0.3", "deploy.timeout_s=10"]


def _clean(cfg: dict[str, Any]) -> Any:
    return Simulation(cfg).run()


def _attacked(tmp_path: Path, cfg: dict[str, Any], attack: type[Outsider], **kw: Any) -> tuple[Any, Outsider]:
    """Deploy ``cfg`` on 2 processes with ``attack`` running from the moment the
    coordinator's session is open (during the join already)."""
    dep = Deployment(cfg, 2, log_dir=tmp_path / "logs")
    with dep:
        a = attack(dep.endpoint, dep.run_id, **kw).start()  # type: ignore[call-arg]
        try:
            res = dep.run()
        finally:
            a.close()
    return res, a


def _check(clean: Any, res: Any, reason: str = "mac") -> dict[str, int]:
    s = res.summary
    assert s["complete"] and s["deploy"]["lost_agents"] == [], s["deploy"]
    assert s["deploy"]["exit_codes"] == {"0": 0, "5": 0}
    assert_identical(clean, res, but_rejections=True)
    rej = {**s["deploy"]["rejected_by_coordinator"]}
    for k, v in s["packets"]["foreign_by_reason"].items():
        rej[k] = max(rej.get(k, 0), v)
    assert rej.get(reason, 0) > 0, rej  # the attack was seen, and dropped for this reason
    return rej


def _only_at_the_tag(res: Any, sent: int) -> None:
    """Every put of an outsider on a process's key that reached a process was dropped at
    its tag (``mac``) by the peer whose key it is, or as not a peer's key (``proc``) by
    the process it names: no other reason, and no more than were sent. How many reached
    a process before its run ended is the machine's (the outsider lags under load), so
    that is not bounded from below beyond one."""
    got = res.summary["packets"]["foreign_by_reason"]
    assert set(got) <= {"mac", "proc"}, got
    assert 0 < got["mac"] <= sent and got.get("proc", 0) <= sent, (got, sent)


class ForgedResult(Outsider):
    """Once the run is under way: one result envelope for process 5 whose archive is
    not a zip archive (``zipfile.BadZipFile`` in an unguarded ``np.load``)."""

    def __init__(self, endpoint: str, run_id: str) -> None:
        super().__init__(endpoint, run_id, listen=(zsession.Keys(run_id).win("*"),))
        self.sent = False

    def react(self, key: str, payload: bytes) -> None:
        if not self.sent:
            meta = json.dumps({"type": "result", "proc": 5, "nonce": "0123456789abcdef"}).encode()
            self.put(self.keys.result(5), b"CZR1" + struct.pack("<I", len(meta)) + meta + b"PK\x03\x04" + bytes(40))
            self.sent = True


def test_a_forged_result_envelope_does_not_crash_the_coordinator(tmp_path: Path) -> None:
    cfg = config.resolve({}, _WIN)
    res, a = _attacked(tmp_path, cfg, ForgedResult)
    assert a.sent
    _check(_clean(cfg), res)


def _moved(batch: bytes, windows: int) -> bytes:
    """A batch (its tag kept) moved ``windows`` windows later, its beacons' ticks with it
    (windows of equal length)."""
    h = list(wire.BATCH.unpack_from(batch))
    span, n = h[8] - h[7], h[9]
    entries = bytearray(batch[wire.HEADER_SIZE:])
    for i in range(n):  # tick and t_send later
        at = i * wire.ENTRY_SIZE
        tick, = struct.unpack_from("<Q", entries, at + 24)
        t, = struct.unpack_from("<d", entries, at + 32)
        struct.pack_into("<Qd", entries, at + 24, tick + windows * span, t + windows * span * 1e-3)
    h[6], h[7], h[8] = h[6] + windows, h[7] + windows * span, h[8] + windows * span
    return wire.BATCH.pack(*h) + bytes(entries)


class BatchesAhead(Outsider):
    """For every batch of window ``w`` a process publishes to the others: that batch
    moved to window ``w + 1`` (its beacons' ticks moved with it, its tag kept), on the
    same key, before the process can send its own (``first valid wins`` at every
    receiving process)."""

    def __init__(self, endpoint: str, run_id: str) -> None:
        super().__init__(endpoint, run_id, listen=(zsession.Keys(run_id).win("*"),))
        self.mine: set[bytes] = set()

    def react(self, key: str, payload: bytes) -> None:
        if payload in self.mine or len(payload) < wire.HEADER_SIZE:
            return
        forged = _moved(payload, 1)
        self.mine.add(forged)
        self.put(key, forged)


def test_forged_batches_for_windows_not_sent_yet_do_not_replace_the_real_ones(tmp_path: Path) -> None:
    cfg = config.resolve({}, [*_WIN, "radio.latency_ms=10"])  # windows of 10 ticks: the forger is first
    res, a = _attacked(tmp_path, cfg, BatchesAhead)
    assert a.count > 10
    assert res.summary["deploy"]["window_ticks"] == 10
    _check(_clean(cfg), res)


class ErrorsWhileJoining(Outsider):
    """From the coordinator's first moment: ``error`` messages of every process id
    on its hello key, until the first batch."""

    def __init__(self, endpoint: str, run_id: str) -> None:
        super().__init__(endpoint, run_id, listen=(zsession.Keys(run_id).win("*"),))
        self.running = False

    def react(self, key: str, payload: bytes) -> None:
        self.running = True

    def act(self) -> None:
        if not self.running:
            for p in range(10):
                self.put(self.keys.hello(p), P.dumps({"type": "error", "proc": p, "nonce": "x" * 16,
                                                      "message": "forged"}))


def test_forged_errors_while_joining_do_not_kill_the_deployment(tmp_path: Path) -> None:
    cfg = config.resolve({}, _WIN)
    res, a = _attacked(tmp_path, cfg, ErrorsWhileJoining)
    assert a.count >= 10 and a.running
    _check(_clean(cfg), res)


def test_a_stranger_cannot_join(tmp_path: Path) -> None:
    """``cosim agent --agents 0-4`` saying hello by the time the join starts, run by
    someone without the run's secret (with a secret of its own): the coordinator does
    not admit it, it receives nothing it can use, and it ends with an error; the run is
    the clean one."""
    import queue

    cfg = config.resolve({}, _WIN)
    dep = Deployment(cfg, 2, log_dir=tmp_path / "logs")
    env = {**os.environ, "COSIM_SECRET_FILE": str(secret_file(tmp_path, "stranger.secret"))}
    heard: queue.SimpleQueue[zsession.Item] = queue.SimpleQueue()
    with dep, zsession.open_session(zsession.SessionSpec(mode="client", connect=(dep.endpoint,))) as z:
        sub = z.declare_subscriber(zsession.Keys(dep.run_id).hello(0), zsession.queue_handler(heard, "hello"))
        stranger = subprocess.Popen(
            [sys.executable, "-m", "cosim", "agent", "--agents", "0-4", "--run-id", dep.run_id,
             "--connect", dep.endpoint, "--startup-timeout", "30"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True, env=env)
        try:
            while (P.open_msg(None, heard.get(timeout=120)[2], P.HELLO_TYPES) or {}).get("pid") != stranger.pid:
                pass  # until the stranger says hello (it does every 0.25 s until its start-up timeout)
            sub.undeclare()
            res = dep.run()  # the join: the coordinator reads the hellos, sends its start
            out, _ = stranger.communicate(timeout=120)
        finally:
            if stranger.poll() is None:
                stranger.kill()
                stranger.wait()
    assert stranger.returncode == 3, out
    assert "running agents" not in out and "no start" in out, out
    assert "authentic" in out, out  # it says why: what it received did not check
    assert res.summary["deploy"]["processes"] == 2
    rej = _check(_clean(cfg), res)
    assert rej.get("mac", 0) >= 1  # its hellos


class Beacons(Outsider):
    """Into a one-process zenoh run: for every real beacon seen, a well-formed one
    from the same sender (on its own key) a tick later, 20 m away from the truth."""

    def __init__(self, endpoint: str, run_id: str) -> None:
        super().__init__(endpoint, run_id, listen=(zsession.Keys(run_id).state("*"),), mode="peer")
        self.mine: set[bytes] = set()

    def react(self, key: str, payload: bytes) -> None:
        if payload in self.mine or len(payload) < wire.BEACON.size:
            return
        f = list(wire.BEACON.unpack_from(payload))
        f[6] += 1  # seq
        f[7] += 1  # tick
        f[8] += 1e-3
        f[9] += 20.0  # x
        forged = wire.BEACON.pack(*f)
        self.mine.add(forged)
        self.put(key, forged)


def test_forged_beacons_do_not_enter_a_one_process_zenoh_run() -> None:
    cfg = with_transport(config.resolve({}, ["sim.duration=0.3"]), "zenoh")
    from cosim.net.zenoh_transport import ZenohTransport

    port = zsession.free_port()
    sim = Simulation(cfg, transport=lambda medium: ZenohTransport(
        medium, run_id="attacked", spec=zsession.SessionSpec(mode="peer", listen=(zsession.loopback(port),))))
    a = Beacons(zsession.loopback(port), "attacked").start()
    try:
        res = sim.run()
    finally:
        a.close()
        sim.close()
    assert a.count > 50
    assert_identical(_clean(with_transport(cfg, "inproc")), res, but_rejections=True)
    assert res.summary["packets"]["foreign_by_reason"].get("mac", 0) > 0


class Tokens(Outsider):
    """Liveliness tokens on each of ``toggle`` (``R/alive/<k>``), declared in one round and
    undeclared in the next, a round at every batch of the run seen (so that the rounds go
    along with the windows, however fast the run) and, unless ``running``, about every
    20 ms from the coordinator's first moments (before any process has joined); and one
    on each of ``hold`` held all along."""

    def __init__(self, endpoint: str, run_id: str, toggle: tuple[str, ...] = (), hold: tuple[str, ...] = (),
                 running: bool = False) -> None:
        super().__init__(endpoint, run_id, listen=(zsession.Keys(run_id).win("*"),))
        self.toggle = [self.keys.alive(k) for k in toggle]
        self.held = [self.z.liveliness().declare_token(self.keys.alive(k)) for k in hold]
        self.tokens: list[Any] = []
        self.rounds = 0  #: rounds so far
        self.running = running

    def react(self, key: str, payload: bytes) -> None:
        self._round()

    def act(self) -> None:
        if not self.running:
            self._round()

    def _round(self) -> None:
        if self.tokens:
            for t in self.tokens:
                t.undeclare()
            self.tokens = []
        else:
            self.tokens = [self.z.liveliness().declare_token(k) for k in self.toggle]
        self.rounds += 1


#: spellings of the keys of live processes that are not their keys (processes 0 and 5; 9, which crashes)
_MISSPELT = ("proc/00", "proc/0/0", "proc/5/0", "proc/000005", "proc/0/7")
_MISSPELT_9 = ("proc/09", "proc/9/0", "proc/9/1")
#: the exact keys of the processes and of the coordinator
_EXACT = ("proc/0", "proc/5", "coordinator")
_CRASH = {"faults": [{"kind": "crash", "agent": 9, "start": 0.1, "restart": 0.2}]}


_TOGGLED = _MISSPELT + _EXACT
_TOGGLED_9 = (*_MISSPELT, *_MISSPELT_9, *_EXACT, "proc/9")


@pytest.mark.parametrize(("faults", "toggle", "hold", "running"), [
    ({}, _TOGGLED, (), False), ({}, _TOGGLED, (), True),
    (_CRASH, _TOGGLED_9, (), False), (_CRASH, _TOGGLED_9, (), True),
    # held on the dying life's key, its token's going is not seen: its silence is its death
    (_CRASH, _MISSPELT + _MISSPELT_9, (*_EXACT, "proc/9", "proc/9/1"), False),
], ids=["from-the-join", "from-the-run", "crash-from-the-join", "crash-from-the-run", "crash-held"])
def test_forged_liveliness_tokens_make_nobody_look_dead(tmp_path: Path, faults: dict[str, Any],
                                                         toggle: tuple[str, ...], hold: tuple[str, ...],
                                                         running: bool) -> None:
    """An outsider's tokens on every spelling of the processes' keys but theirs, on their
    exact keys and the coordinator's, from before the join (or from the run's first
    window) to the end, with and without a crash fault: nobody is lost, the run is the
    clean one. What it proves does not depend on when a token comes (before a process
    joined, after, while it runs): a misspelt key is no process's, and a token's going
    is taken as a loss only once zenoh finds no token left on the key."""
    timeout = 5.0 if hold else 10.0  # held: the dying life's silence is its death, after deploy.timeout_s
    cfg = config.resolve(faults, ["sim.duration=0.3", f"deploy.timeout_s={timeout}", 'deploy.on_agent_loss="stop"'])
    said: list[str] = []
    dep = Deployment(cfg, 3 if faults else 2, log_dir=tmp_path / "logs", log=said.append)
    with dep:
        a = Tokens(dep.endpoint, dep.run_id, toggle, hold, running).start()
        try:
            res = dep.run()
        finally:
            a.close()
    assert a.rounds > 10
    s = res.summary
    d = s["deploy"]
    assert s["complete"] and d["lost_agents"] == [], "\n".join([str(d["lost_agents"]), *said])
    assert set(d["exit_codes"].values()) == {0}, d["exit_codes"]
    assert d["rejected_by_coordinator"].get("proc", 0) > 0  # the misspelt ones reached it, and were dropped
    if faults:
        assert [(e["event"], e["life"]) for e in d["crashes"]] == [("crash", 0), ("died", 0), ("restart", 1)]
        assert d["former_exit_codes"] == {"9": [-9]}
        died = [x for x in said if "died as its crash fault says" in x]
        assert len(died) == 1 and (("silent for" in died[0]) == bool(hold)), died
    assert_identical(_clean(cfg), res, but_rejections=True)


class Crashes(Outsider):
    """Once the run is under way: sessions that end (as a crashed process's would)
    holding tokens on every process's key and on the coordinator's."""

    def __init__(self, endpoint: str, run_id: str) -> None:
        super().__init__(endpoint, run_id, listen=(zsession.Keys(run_id).win("*"),))
        self.endpoint = endpoint
        self.running = False
        self.rounds = 0

    def react(self, key: str, payload: bytes) -> None:
        self.running = True

    def act(self) -> None:
        if self.running and self.rounds < 5:
            with zsession.open_session(zsession.SessionSpec(mode="client", connect=(self.endpoint,))) as z:
                for k in ("coordinator", "proc/0", "proc/5"):
                    z.liveliness().declare_token(self.keys.alive(k))
            self.rounds += 1


def test_an_outsiders_session_ending_with_tokens_makes_nobody_look_dead(tmp_path: Path) -> None:
    cfg = config.resolve({}, ["sim.duration=0.5", "deploy.timeout_s=10", 'deploy.on_agent_loss="stop"'])
    res, a = _attacked(tmp_path, cfg, Crashes)
    assert a.rounds == 5
    assert res.summary["complete"] and res.summary["deploy"]["lost_agents"] == []
    assert_identical(_clean(cfg), res, but_rejections=True)


def test_a_process_claiming_agents_already_taken_is_rejected(tmp_path: Path) -> None:
    """Not an outsider: processes holding the secret that claim agents another process
    hosts (the same ``--agents 0-4`` again, or ``3-6``) during the join are rejected
    with the reason, and end with an error; the run goes on with the first one."""
    import queue
    import threading

    from cosim.deploy.coordinator import Coordinator
    from cosim.net import auth

    cfg = config.resolve({}, _WIN)
    secret = secret_file(tmp_path)
    ep = zsession.loopback(zsession.free_port())
    said: queue.SimpleQueue[str] = queue.SimpleQueue()
    coord = Coordinator(cfg, "dup", zsession.SessionSpec(mode="router", listen=(ep,)),
                        secret=auth.read_secret_file(secret), log=said.put)
    results: list[Any] = []

    def agent(ids: str) -> subprocess.Popen[str]:
        return subprocess.Popen([sys.executable, "-m", "cosim", "agent", "--agents", ids, "--run-id", "dup",
                                 "--connect", ep, "--secret-file", str(secret), "--startup-timeout", "120"],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                text=True, env={**os.environ, "COLUMNS": "1000"})

    procs: list[subprocess.Popen[str]] = []
    with coord:
        t = threading.Thread(target=lambda: results.append(coord.run()), daemon=True)
        t.start()
        try:
            procs.append(agent("0-4"))
            while "process 0 joined" not in said.get(timeout=120):
                pass
            procs += [agent("0-4"), agent("3-6")]
            dup_out = [p.communicate(timeout=120)[0] for p in procs[1:]]
            procs.append(agent("5-9"))
            t.join(timeout=300)
            outs = [p.communicate(timeout=60)[0] for p in (procs[0], procs[3])]
        finally:
            for p in procs:
                if p.poll() is None:
                    p.kill()
                    p.wait()
    assert not t.is_alive() and len(results) == 1
    assert [p.returncode for p in procs] == [0, 3, 3, 0], [*dup_out, *outs]
    assert "rejected" in dup_out[0] and "agents [0, 1, 2, 3, 4] are hosted by another process" in dup_out[0]
    assert "rejected" in dup_out[1] and "agents [3, 4] are hosted by another process" in dup_out[1]
    res = results[0]
    assert res.summary["deploy"]["assignment"] == {"0": [0, 1, 2, 3, 4], "5": [5, 6, 7, 8, 9]}
    assert res.summary["complete"]
    assert_identical(_clean(cfg), res, but_rejections=True)


# -- the batches the processes send each other (no one in the middle checks them) -----------------
class Substitutes(Outsider):
    """For every batch of window ``w`` a process publishes: the same batch with a byte of
    its entries changed (its tag kept); the batch moved to window ``w + 1`` and tagged
    under a secret of the outsider's own (a well-formed batch with a well-formed tag,
    ahead of the real one); and the real batch as it was on the other process's key."""

    def __init__(self, endpoint: str, run_id: str) -> None:
        from cosim.net import auth

        super().__init__(endpoint, run_id, listen=(zsession.Keys(run_id).win("*"),))
        self.own = auth.RunAuth(auth.new_secret(), run_id)
        self.mine: set[bytes] = set()

    def _put(self, key: str, payload: bytes) -> None:
        self.mine.add(payload)
        self.put(key, payload)

    def react(self, key: str, payload: bytes) -> None:
        if payload in self.mine or len(payload) < wire.HEADER_SIZE + 16:
            return
        p = int(key.rsplit("/", 1)[1])
        if len(payload) > wire.HEADER_SIZE + wire.ENTRY_SIZE:
            b = bytearray(payload)
            b[wire.HEADER_SIZE + 44] ^= 0x01  # a coordinate of the first entry
            self._put(key, bytes(b))
        ahead = _moved(payload[:-16], 1)
        self._put(key, self.own.channel("batch", key, "0" * 16).seal(ahead))
        self._put(self.keys.win(5 if p == 0 else 0), payload)


def test_batches_substituted_on_the_way_between_processes_are_dropped(tmp_path: Path) -> None:
    cfg = config.resolve({}, [*_WIN, "radio.latency_ms=10"])  # windows of 10 ticks: the forger is first
    res, a = _attacked(tmp_path, cfg, Substitutes)
    assert a.count > 30
    _check(_clean(cfg), res)
    _only_at_the_tag(res, a.count)  # each receiver drops what it gets of them, at the tag


class Recorder(Outsider):
    """Keeps every batch a run's processes publish, by key and window."""

    def __init__(self, endpoint: str, run_id: str) -> None:
        super().__init__(endpoint, run_id, listen=(zsession.Keys(run_id).win("*"),))
        self.batches: dict[tuple[str, int], bytes] = {}

    def react(self, key: str, payload: bytes) -> None:
        if len(payload) >= wire.HEADER_SIZE:
            self.batches[key, wire.BATCH.unpack_from(payload)[6]] = payload


class EarlierRun(Outsider):
    """Replays the real batches of an earlier run of the same run id under the same
    secret (``earlier``: by key and window): for every batch of window ``w`` seen, the
    earlier run's batches of window ``w + 1`` on every process's key, ahead of the real ones."""

    def __init__(self, endpoint: str, run_id: str, earlier: dict[tuple[str, int], bytes]) -> None:
        super().__init__(endpoint, run_id, listen=(zsession.Keys(run_id).win("*"),))
        self.earlier = earlier
        self.sent: set[tuple[str, int]] = set()

    def react(self, key: str, payload: bytes) -> None:
        if payload in self.earlier.values() or len(payload) < wire.HEADER_SIZE:
            return
        w = wire.BATCH.unpack_from(payload)[6] + 1
        for (k, ew), old in self.earlier.items():
            if ew == w and (k, ew) not in self.sent:
                self.sent.add((k, ew))
                self.put(k, old)


def test_batches_of_an_earlier_run_of_the_same_id_and_secret_are_dropped(tmp_path: Path) -> None:
    """The batches' tags are bound to the instance that sent them: an earlier run with the
    same run id and secret (another seed: other beacons) replayed into a run, each batch
    ahead of the real one of its window, does not change it."""
    from cosim.net import auth

    secret = auth.new_secret()
    sets = [*_WIN, "radio.latency_ms=10"]
    first = Deployment(config.resolve({}, [*sets, "run.seed=2"]), 2, log_dir=tmp_path / "one", run_id="again",
                       secret=secret)
    with first:
        rec = Recorder(first.endpoint, "again").start()
        try:
            first.run()
        finally:
            rec.close()
    assert len(rec.batches) == 2 * 30
    cfg = config.resolve({}, sets)
    dep = Deployment(cfg, 2, log_dir=tmp_path / "two", run_id="again", secret=secret)
    with dep:
        a = EarlierRun(dep.endpoint, "again", rec.batches).start()
        try:
            res = dep.run()
        finally:
            a.close()
    assert len(a.sent) > 20
    _check(_clean(cfg), res)
    _only_at_the_tag(res, len(a.sent))


# -- what an agent process keeps while it joins ------------------------------------------------------
def test_a_flood_of_batches_while_joining_is_not_kept(tmp_path: Path) -> None:
    """While the coordinator waits for its second agent process, an outsider puts 40
    payloads of 2 MB on ``win/5`` and 300 of 16 kB on keys of processes that do not exist:
    the first process, joining, keeps at most :data:`cosim.deploy.early.EARLY_PER_KEY` per
    key and :data:`cosim.deploy.early.EARLY_BYTES` in all (the rest dropped and counted as
    ``early``), and the run is the clean one. The agent processes and the coordinator run
    in this process (threads), to look at what the first one keeps."""
    import queue
    import threading
    import time

    import zenoh

    from cosim.deploy import agent, early
    from cosim.deploy.coordinator import Coordinator
    from cosim.deploy.launch import AGENT_LISTEN
    from cosim.net import auth

    cfg = config.resolve({}, _WIN)
    secret = auth.new_secret()
    ep = zsession.loopback(zsession.free_port())
    said: queue.SimpleQueue[str] = queue.SimpleQueue()
    coord = Coordinator(cfg, "flood", zsession.SessionSpec(mode="router", listen=(ep,)), secret=secret, log=said.put)
    spec = zsession.SessionSpec(mode="peer", connect=(ep,), listen=(AGENT_LISTEN,))  # as cosim deploy's
    first, second = (agent.AgentProcess(ids, "flood", spec, secret=secret) for ids in ([0, 1, 2, 3, 4], [5, 6, 7, 8, 9]))
    results: list[Any] = []
    codes: list[int] = []
    threads = [threading.Thread(target=lambda: results.append(coord.run()), daemon=True),
               threading.Thread(target=lambda: codes.append(first.run()), daemon=True),
               threading.Thread(target=lambda: codes.append(second.run()), daemon=True)]
    big, small = [(zsession.Keys("flood").win(5), bytes(2_000_000))] * 40, \
        [(zsession.Keys("flood").win(100 + k), bytes(16_000)) for k in range(300)]
    peak = 0
    with coord:
        threads[0].start()
        threads[1].start()
        while "process 0 joined" not in said.get(timeout=120):
            pass
        with zsession.open_session(zsession.SessionSpec(mode="client", connect=(ep,))) as z:
            # each payload once the one before has reached the joining process (kept or counted):
            # the whole flood at once can fill zenoh's queues on a loaded machine, and zenoh then
            # closes the link (an outsider's flood may cost a delay: wire.md), which is not this test
            for sent, (key, payload) in enumerate(big + small, start=1):
                z.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
                deadline = time.monotonic() + 120
                while len(first._early.items) + first.rejected.get("early", 0) < sent:
                    peak = max(peak, first._early.nbytes)
                    assert time.monotonic() < deadline, (sent, len(first._early.items), first.rejected)
                    time.sleep(0.001)  # the payload is on its way to the joining process: it signals nothing
            peak = max(peak, first._early.nbytes)
            kept = [(k, len(p)) for _, k, p, _ in first._early.items]
        threads[2].start()
        for t in threads:
            t.join(timeout=300)
    assert not any(t.is_alive() for t in threads) and codes == [0, 0] and len(results) == 1
    assert 0 < peak <= early.EARLY_BYTES, peak
    per_key = {k: sum(1 for x, _ in kept if x == k) for k, _ in kept}
    assert max(per_key.values()) <= early.EARLY_PER_KEY
    assert first.rejected.get("early", 0) == len(big) + len(small) - len(kept) > len(big)
    res = results[0]
    assert res.summary["complete"] and res.summary["deploy"]["lost_agents"] == []
    assert res.summary["packets"]["foreign_by_reason"]["early"] == first.rejected["early"]
    assert_identical(_clean(cfg), res, but_rejections=True)


def test_once_the_instances_are_known_a_joining_process_keeps_only_authentic_batches() -> None:
    """A new life learns the others' instances from its ``restart``: what it kept unchecked
    is checked then, and from then on only batches whose tag checks are kept."""
    from cosim.deploy.early import EarlyBatches
    from cosim.deploy.peers import batch_channels
    from cosim.net import auth

    keys = zsession.Keys("early")
    a = auth.RunAuth(auth.new_secret(), "early")
    real = {p: a.channel("batch", keys.win(p), f"{p:016x}").seal(b"batch of %d" % p) for p in (0, 5)}
    forged = auth.RunAuth(auth.new_secret(), "early").channel("batch", keys.win(0), f"{0:016x}").seal(b"forged")
    early = EarlyBatches()
    rejected: dict[str, int] = {}
    for key, payload in ((keys.win(0), forged), (keys.win(0), real[0]), (keys.win("00"), real[0]),
                         (keys.win(7), b"x" * 40)):
        early.add(("win", key, payload, 0.0), rejected)
    assert len(early.items) == 3 and rejected == {"proc": 1}  # unchecked, but not on a misspelt key
    chans = {keys.win(p): ch for p, ch in batch_channels(a, keys, 9, {0: f"{0:016x}", 5: f"{5:016x}"}).items()}
    early.know(chans, rejected)
    assert [i[2] for i in early.items] == [real[0]] and rejected == {"proc": 2, "mac": 1}
    for key, payload in ((keys.win(5), forged), (keys.win(5), real[5]), (keys.win(0), real[5])):
        early.add(("win", key, payload, 0.0), rejected)
    assert [i[2] for i in early.items] == [real[0], real[5]] and rejected == {"proc": 2, "mac": 3}
    assert early.nbytes == len(real[0]) + len(real[5])
    assert [i[2] for i in early.take()] == [real[0], real[5]] and early.items == [] and early.nbytes == 0
