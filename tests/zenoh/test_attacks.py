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
        medium, cfg, run_id="attacked", spec=zsession.SessionSpec(mode="peer", listen=(zsession.loopback(port),))))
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
    """Liveliness tokens on every process's key and on the coordinator's, declared
    and undeclared over and over while the real ones live; and, to show that its
    tokens do reach the others, the same on the key of a process that does not exist
    (``proc/77``), seen by an observer's session."""

    def __init__(self, endpoint: str, run_id: str) -> None:
        import queue

        super().__init__(endpoint, run_id)
        self.rounds = 0
        self.seen: queue.SimpleQueue[zsession.Item] = queue.SimpleQueue()
        self.observer = zsession.open_session(zsession.SessionSpec(mode="client", connect=(endpoint,)))
        self.watch = self.observer.liveliness().declare_subscriber(
            self.keys.alive("**"), zsession.liveliness_handler(self.seen, "live"))

    def act(self) -> None:
        keys = [self.keys.alive(k) for k in ("coordinator", "proc/0", "proc/5", "proc/77")]
        tokens = [self.z.liveliness().declare_token(k) for k in keys]
        for t in tokens:
            t.undeclare()
        self.rounds += 1

    def drops(self) -> dict[str, int]:
        """Liveliness ``-`` the observer saw, by the key's last part after ``alive/``."""
        out: dict[str, int] = {}
        while not self.seen.empty():
            _, key, kind, _ = self.seen.get()
            if kind == b"-":
                who = key.split("/alive/", 1)[1]
                out[who] = out.get(who, 0) + 1
        return out

    def close(self) -> None:
        super().close()
        self.watch.undeclare()
        self.observer.close()


def test_forged_liveliness_tokens_make_nobody_look_dead(tmp_path: Path) -> None:
    """Zenoh counts the tokens on a key: one declared and undeclared by an outsider
    while the real one lives sends no ``-`` to the subscribers (on a key without a
    real token, it does)."""
    cfg = config.resolve({}, ["sim.duration=0.3", "deploy.timeout_s=10", 'deploy.on_agent_loss="stop"'])
    res, a = _attacked(tmp_path, cfg, Tokens)
    assert a.rounds > 10
    drops = a.drops()
    assert drops.get("proc/77", 0) > 10, drops  # the outsider's tokens reach the others' subscribers
    # but not while a real token lives on the key: the coordinator's, all along (the processes'
    # keys, seen drop before their processes started, are then covered just as well)
    assert drops.get("coordinator", 0) == 0, drops
    s = res.summary
    assert s["complete"] and s["deploy"]["lost_agents"] == [] and s["deploy"]["exit_codes"] == {"0": 0, "5": 0}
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
