"""Keys are taken only as the run spells them, and a liveliness token's going is a hint,
never a proof: the coordinator's and an agent process's intake, without zenoh (the
session is a :class:`tests.zenoh.zhelpers.FakeSession` whose liveliness queries say
which tokens are declared)."""

from __future__ import annotations

from typing import Any

import pytest

from cosim import config
from cosim.deploy import protocol as P
from cosim.deploy.coordinator import Coordinator, ProcInfo, proc_life_of_key, proc_of_key
from cosim.net import auth, wire, zsession
from tests.zenoh.zhelpers import FakeSession, Pub

RUN = "keys"
KEYS = zsession.Keys(RUN)
SECRET = bytes(range(32))
A = auth.RunAuth(SECRET, RUN)
INSTANCES = {0: "a0" * 8, 5: "a5" * 8, 9: "a9" * 8}
#: the real tokens of the run: processes 0 (agents 0-4), 5 (5-8) and 9 (agent 9, which crashes), and the coordinator
REAL = (KEYS.alive("proc/0"), KEYS.alive("proc/5"), KEYS.alive("proc/9"), KEYS.alive("coordinator"))

#: spellings of a live process's key that are not its key (leading zeros, life 0 as a suffix)
MISSPELT = ["proc/00", "proc/0/0", "proc/5/0", "proc/000005", "proc/09", "proc/9/0"]
#: the key of a life that is not the process's (life 7 of process 0, the new life of process 9 before it is asked for)
OTHER_LIFE = ["proc/0/7", "proc/9/1"]
#: the exact keys of live processes
EXACT = ["proc/0", "proc/5", "proc/9"]


@pytest.mark.parametrize(("tail", "want"), [
    ("proc/0", (0, 0)), ("proc/5", (5, 0)), ("proc/10", (10, 0)), ("proc/9/1", (9, 1)), ("proc/0/7", (0, 7)),
    *((t, (None, 0)) for t in MISSPELT),
    ("proc/9/01", (None, 0)), ("proc/+5", (None, 0)), ("proc/²", (None, 0)), ("proc/5/", (None, 0)),
    ("proc/1/2/3", (None, 0)), ("proc/", (None, 0)), ("proc/1234567890", (None, 0))])
def test_a_token_key_is_a_process_life_only_as_the_keys_spell_it(tail: str, want: tuple[int | None, int]) -> None:
    key = KEYS.alive(tail)
    assert proc_life_of_key(key) == want
    if want[0] is not None:
        p, life = want
        assert KEYS.alive(f"proc/{p}" + (f"/{life}" if life else "")) == key  # the one spelling


@pytest.mark.parametrize("chunk", ["00", "05", "000005", "+5", "-0", " 5", "5 ", "²", "", "1234567890"])
def test_a_process_or_agent_id_is_spelled_one_way(chunk: str) -> None:
    assert proc_of_key(KEYS.win(chunk)) is None and proc_of_key(KEYS.status(chunk)) is None
    assert wire.key_sender(KEYS.state(chunk)) is None and zsession.key_id(chunk) is None
    assert proc_of_key(KEYS.win(5)) == 5 and wire.key_sender(KEYS.state(0)) == 0 and zsession.key_id("10") == 10


# -- the coordinator -----------------------------------------------------------------------------
@pytest.fixture()
def coordinator() -> Coordinator:
    """A coordinator (no session) whose processes 0, 5 and 9 have joined; agent 9 crashes."""
    cfg = config.resolve({"faults": [{"kind": "crash", "agent": 9, "start": 0.05, "restart": 0.08}]},
                         ["sim.duration=0.1"])
    spec = zsession.SessionSpec(mode="router", listen=(zsession.loopback(zsession.free_port()),))
    c = Coordinator(cfg, RUN, spec, secret=SECRET)
    c.bus.attach(FakeSession(REAL), Pub(), Pub())
    for p, agents in ((0, [0, 1, 2, 3, 4]), (5, [5, 6, 7, 8]), (9, [9])):
        c.roster.add(ProcInfo(p, agents), INSTANCES[p])
    return c


def _toggle(c: Coordinator, tail: str, running: bool) -> None:
    """An outsider's token on ``R/alive/<tail>``, declared and undeclared, as the coordinator sees it."""
    for kind in (b"+", b"-"):
        item = ("live", KEYS.alive(tail), kind, 0.0)
        c._running(item) if running else c.join.take(item, started=True)


def _unhurt(c: Coordinator) -> None:
    assert c.lost == [] and all(p.alive for p in c.procs.values()), c.lost
    assert [e for e in c.crash_events if e["event"] == "died"] == []


@pytest.mark.parametrize("running", [False, True], ids=["joining", "running"])
@pytest.mark.parametrize("tail", MISSPELT + OTHER_LIFE)
def test_a_token_on_a_key_of_no_live_life_is_not_a_loss(coordinator: Coordinator, tail: str, running: bool) -> None:
    """Not asked about either: a misspelt key is dropped and counted (``proc``)."""
    _toggle(coordinator, tail, running)
    _unhurt(coordinator)
    assert coordinator.bus._z.asked == []
    assert coordinator.rejected == ({"proc": 2} if tail in MISSPELT else {}), coordinator.rejected


@pytest.mark.parametrize(("tail", "phase"), [*((t, "joining") for t in EXACT), *((t, "running") for t in EXACT),
                                           ("proc/9", "dying")])
def test_a_token_going_while_the_real_one_lives_is_refuted(coordinator: Coordinator, tail: str, phase: str) -> None:
    """On its exact key: asked, a token is still there: counted (``liveliness``), nothing else.
    ``dying``: process 9's life 0 is about to die (crash fault), its death not come yet."""
    c = coordinator
    if phase == "dying":
        c.procs[9].down, c.procs[9].dying = True, 0
    _toggle(c, tail, phase != "joining")
    _unhurt(c)
    assert c.bus._z.asked == [KEYS.alive(tail)] and c.rejected == {"liveliness": 1}, (c.bus._z.asked, c.rejected)
    assert c.procs[9].dying == (0 if phase == "dying" else None)


@pytest.mark.parametrize("running", [False, True], ids=["joining", "running"])
def test_a_token_going_with_no_answer_is_no_loss(coordinator: Coordinator, running: bool) -> None:
    """The query fails (no answer in time): that proves nothing, the silence bound decides."""
    coordinator.bus._z.answer = False
    _toggle(coordinator, "proc/5", running)
    _unhurt(coordinator)
    assert coordinator.rejected == {"liveliness": 1}


def test_a_token_going_with_none_left_on_its_key_is_a_loss(coordinator: Coordinator) -> None:
    """The killed process: its token went and no token is left there."""
    c = coordinator
    c.bus._z.tokens.discard(KEYS.alive("proc/5"))
    with pytest.raises(P.DeployError, match=r"agent process 5 .* went away before the run started"):
        c.join.take(("live", KEYS.alive("proc/5"), b"-", 0.0), started=True)
    c._running(("live", KEYS.alive("proc/5"), b"-", 0.0))
    assert [x["proc"] for x in c.lost] == [5] and "none is left on its key" in c.lost[0]["reason"]
    c.procs[9].down, c.procs[9].dying = True, 0  # process 9 dies as its crash fault says
    c.bus._z.tokens.discard(KEYS.alive("proc/9"))
    c._running(("live", KEYS.alive("proc/9"), b"-", 0.0))
    assert [(e["proc"], e["event"]) for e in c.crash_events] == [(9, "died")] and c.procs[9].dying is None


def test_a_dying_life_whose_token_is_held_dies_by_its_silence(coordinator: Coordinator) -> None:
    """Someone else's token on the dying life's key hides its going: its silence for
    ``deploy.timeout_s`` is its death."""
    c = coordinator
    info = c.procs[9]
    info.down, info.dying = True, 0
    c.liveness.check_silence()
    assert info.dying == 0  # heard from just now
    info.last_seen -= c.timeout_s + 1
    c.liveness.check_silence()
    assert info.dying is None and [(e["proc"], e["event"]) for e in c.crash_events] == [(9, "died")]
    assert c.lost == []
    info.down, info.restart_due = False, True  # its back window is reached: the new life is asked for at its death
    info.dying = 0
    c.spawn = lambda *_: None
    c.liveness.check_silence()
    assert [e["event"] for e in c.crash_events] == ["died", "died", "restart"] and info.restarting
    assert c.lost == []  # the new life is not lost for the old one's silence


def test_a_new_life_not_yet_admitted_has_no_token_to_lose(coordinator: Coordinator) -> None:
    """Process 9's new life is asked for: a token going on its key before its hello proves
    nothing (it declares its token before its hello); once admitted, it is asked about."""
    c = coordinator
    info = c.procs[9]
    info.life, info.instance, info.restarting = 1, None, True
    c.bus._z.tokens = set()
    c._running(("live", KEYS.alive("proc/9/1"), b"-", 0.0))
    assert c.lost == [] and c.bus._z.asked == []
    c.roster.admit(info, "b9" * 8)
    c.bus._z.tokens = {KEYS.alive("proc/9/1")}
    c._running(("live", KEYS.alive("proc/9/1"), b"-", 0.0))
    assert c.lost == [] and c.bus._z.asked == [KEYS.alive("proc/9/1")]


# -- a real message moved to another spelling of its key -------------------------------------------
def _status(p: int, beat: int) -> bytes:
    msg = {"type": "status", "proc": p, "instance": INSTANCES[p], "beat": beat, "tick": 10, "t": 0.01,
           "total_ticks": 100, "agents": [], "packets": {}, "sync": {}, "in_flight": 0}
    return P.seal_msg(A.channel("status", KEYS.status(p)), msg)


def test_a_real_status_moved_to_a_misspelt_key_is_refused_by_its_key(coordinator: Coordinator) -> None:
    c = coordinator
    real = _status(0, 1)
    c._running(("status", KEYS.status(0), real, 0.0))
    assert c.procs[0].status_beat == 1 and c.rejected == {}
    for key in (KEYS.status("00"), KEYS.status("000")):
        c._running(("status", key, real, 0.0))
        c._running(("status", key, _status(0, 2), 0.0))  # newer, but not on its key either
    assert c.procs[0].status_beat == 1 and c.rejected == {"proc": 4}, c.rejected  # not "seq": not its key


def test_a_real_hello_moved_to_a_misspelt_key_is_refused_by_its_key(coordinator: Coordinator) -> None:
    c = coordinator
    hello = {"type": "hello", "proc": 5, "instance": INSTANCES[5], "agents": [5, 6, 7, 8],
             "protocol": P.PROTOCOL, "pid": 1, "host": "h"}
    real = P.seal_msg(A.channel("hello", KEYS.hello(5)), hello)
    c.join.take(("hello", KEYS.hello(5), real, 0.0), started=False)
    assert c.rejected == {}  # its hello again
    c.join.take(("hello", KEYS.hello("05"), real, 0.0), started=False)
    c._running(("hello", KEYS.hello("005"), real, 0.0))
    assert c.rejected == {"proc": 2}, c.rejected


def test_a_result_or_batch_moved_to_a_misspelt_key_is_refused(coordinator: Coordinator) -> None:
    c = coordinator
    meta = {"type": "result", "proc": 0, "instance": INSTANCES[0], "agents": [0, 1, 2, 3, 4], "complete": True,
            "end_tick": 100, "wall_s": 1.0, "sim_wall_s": 1.0, "summary": {}, "in_flight": 0, "sync": {}}
    import numpy as np

    c._running(("result", KEYS.result("00"), P.pack_result(A.channel("result", KEYS.result(0)), meta,
                                                           {"t": np.zeros(1)}), 0.0))
    batch = c.procs[0].batch_ch.seal(wire.encode_batch(np.zeros((0, wire.ROW_WIDTH)), c.bus.run_hash, 0, 0, 0, 1))
    c.windows.batch(KEYS.win("00"), batch)
    assert c.procs[0].result is None and c.rejected == {"proc": 2}, c.rejected


# -- an agent process: the coordinator's token ----------------------------------------------------
def _transport(session: FakeSession) -> Any:
    import queue

    from cosim.config import build
    from cosim.deploy.control import ControlReader
    from cosim.deploy.peers import Peers
    from cosim.deploy.sync import WindowPlan, WindowTransport
    from cosim.net.medium import Medium
    from radios import Radio

    cfg = config.resolve({}, ["sim.duration=0.1"])
    medium = Medium(Radio(build.radio(cfg), 1, 10), 1e-3)
    plan = WindowPlan(proc=0, procs={0: [0, 1, 2, 3, 4], 5: [5, 6, 7, 8, 9]}, window_ticks=1, total_ticks=100,
                      timeout_s=1.0, status_ticks=100)
    peers = Peers(A, KEYS, 0, {0: INSTANCES[0], 5: INSTANCES[5]}, plan.schedule, medium.counters.foreign, {})
    return WindowTransport(medium, session, KEYS, plan, queue.SimpleQueue(), 10, 1e-3,
                           batch_ch=A.channel("batch", KEYS.win(0), INSTANCES[0]), peers=peers,
                           ctl=ControlReader(A.channel("ctl", KEYS.ctl), {}),
                           coord_ch=A.channel("status", KEYS.status("coordinator")))


@pytest.mark.parametrize("answer", [True, False], ids=["token-there", "no-answer"])
def test_an_agent_process_does_not_take_a_forged_token_going_for_the_coordinators(answer: bool) -> None:
    session = FakeSession(REAL, answer=answer)
    tr = _transport(session)
    for kind in (b"+", b"-", b"+", b"-"):
        tr._handle(("live", KEYS.alive("coordinator"), kind, 0.0))
    assert session.asked == [KEYS.alive("coordinator")] * 2
    assert tr.medium.counters.foreign == {"liveliness": 2}


def test_an_agent_process_ends_once_the_coordinators_token_is_gone() -> None:
    tr = _transport(FakeSession())
    with pytest.raises(P.DeployError, match=r"the coordinator went away .* none is left there"):
        tr._handle(("live", KEYS.alive("coordinator"), b"-", 0.0))
