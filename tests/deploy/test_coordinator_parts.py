"""The coordinator's parts, each alone (:mod:`cosim.deploy.coordinator`): no zenoh
session and no process; each is made from a plan and what it is given, fed messages or
calls, and what it decides is checked (its own state, what it sent, what it counted)."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cosim import config
from cosim.deploy import protocol as P
from cosim.deploy.coordinator.bus import Bus, Clock
from cosim.deploy.coordinator.gather import deploy_summary, merged
from cosim.deploy.coordinator.join import Join, start_msg
from cosim.deploy.coordinator.liveness import Liveness
from cosim.deploy.coordinator.partial import Partial
from cosim.deploy.coordinator.plan import Plan
from cosim.deploy.coordinator.replay import Replay
from cosim.deploy.coordinator.roster import ProcInfo, Roster
from cosim.deploy.coordinator.statuses import Statuses
from cosim.deploy.coordinator.windows import WindowLog, Windows
from cosim.net import auth, wire, zsession
from tests.zenoh.zhelpers import FakeSession, Pub

RUN = "parts"
KEYS = zsession.Keys(RUN)
SECRET = bytes(range(32))
A = auth.RunAuth(SECRET, RUN)
SPEC = zsession.SessionSpec(mode="router", listen=("tcp/127.0.0.1:1",))  # never opened
#: process -> its agents, and the instance admitted as it
PROCS = {0: [0, 1, 2, 3, 4], 5: [5, 6, 7, 8], 9: [9]}
INSTANCES = {0: "a0" * 8, 5: "a5" * 8, 9: "a9" * 8}


def _plan(*sets: str, faults: list[dict[str, Any]] | None = None) -> Plan:
    """Ten agents, 5 ticks of 1 ms (one window each)."""
    return Plan.of(config.resolve({"faults": faults or []}, ["sim.duration=0.005", *sets]), RUN)


CRASH = [{"kind": "crash", "agent": 9, "start": 0.002, "restart": 0.004}]  # dies after window 2, back at 4


def _bus(n: int = 10, left: set[str] | None = None) -> tuple[Bus, Pub, list[str]]:
    """A bus with stand-ins for its session and publishers; what it says for the user."""
    said: list[str] = []
    bus = Bus(KEYS, SPEC, SECRET, n, {}, Clock(), said.append, replays=False)
    ctl = Pub()
    bus.attach(FakeSession(tuple(left or ())), ctl, Pub())
    return bus, ctl, said


def _sent(ctl: Pub) -> list[dict[str, Any]]:
    """The control messages sent, each checked against its schema on the control channel."""
    msgs = [P.open_msg(A.channel("ctl", KEYS.ctl), p, P.CTL_TYPES) for p in ctl.puts]
    assert all(m is not None for m in msgs), "a control message that its readers would drop"
    return [m for m in msgs if m is not None]


def _roster(bus: Bus, procs: dict[int, list[int]] = PROCS) -> Roster:
    r = Roster(10, bus.batch_channel)
    for p, agents in procs.items():
        r.add(ProcInfo(p, list(agents)), INSTANCES[p])
    return r


def _hello(p: int, agents: list[int], instance: str, **over: Any) -> bytes:
    msg = {"type": "hello", "proc": p, "instance": instance, "agents": agents, "protocol": P.PROTOCOL,
           "pid": 100 + p, "host": "h", **over}
    return P.seal_msg(A.channel("hello", KEYS.hello(p)), msg)


def _batch(roster: Roster, p: int, window: int, plan: Plan, rows: np.ndarray | None = None) -> bytes:
    start, end = plan.schedule.span(window)
    body = wire.encode_batch(np.zeros((0, wire.ROW_WIDTH)) if rows is None else rows, wire.run_hash(RUN), p,
                             window, start, end)
    ch = roster[p].batch_ch
    assert ch is not None
    return ch.seal(body)


# -- the plan -------------------------------------------------------------------------------------
def test_the_plan_is_fixed_and_says_the_windows_and_the_crashes() -> None:
    plan = _plan(faults=CRASH)
    assert (plan.n, plan.total_ticks, plan.n_windows, plan.window_ticks) == (10, 5, 5, 1)
    (c,) = plan.crashes
    assert (c.agent, c.die_window, c.back_window) == (9, 2, 4) and plan.crash_of(9) is c
    assert plan.window_rule() == {"lookahead": 1, "beacon_ticks": 1, "phases": [4], "cap": 0}
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.timeout_s = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(("kw", "match"), [({"realtime": 0.0}, "--realtime factor must be > 0"),
                                           ({"realtime": 1.0}, "crash faults and --realtime")])
def test_a_plan_that_cannot_be_deployed_names_why(kw: dict[str, Any], match: str) -> None:
    cfg = config.resolve({"faults": CRASH}, ["sim.duration=0.005"])
    with pytest.raises(config.ConfigError, match=match):
        Plan.of(cfg, RUN, **kw)


# -- the bus --------------------------------------------------------------------------------------
def test_the_bus_numbers_its_messages_and_opens_only_a_message_on_its_own_key() -> None:
    bus, ctl, said = _bus()
    bus.send({"type": "hold"})
    bus.send({"type": "hold"})
    assert [(m["session"], m["seq"]) for m in _sent(ctl)] == [(bus.session, 1), (bus.session, 2)]
    real = _hello(5, [5, 6, 7, 8], INSTANCES[5])
    p, msg = bus.open_msg("hello", KEYS.hello(5), real, P.HELLO_TYPES)
    assert p == 5 and msg is not None and msg["agents"] == [5, 6, 7, 8]
    assert bus.open_msg("hello", KEYS.hello("05"), real, P.HELLO_TYPES) == (None, None)  # misspelt
    assert bus.open_msg("hello", KEYS.hello(6), real, P.HELLO_TYPES) == (None, None)  # another's tag
    assert bus.open_msg("hello", KEYS.hello(10), real, P.HELLO_TYPES) == (None, None)  # no such agent
    assert bus.rejected == {"proc": 2, "mac": 1}, bus.rejected
    bus.reject(5, msg, "because")
    assert _sent(ctl)[-1] == {"type": "reject", "proc": 5, "instance": INSTANCES[5], "reason": "because",
                              "session": bus.session, "seq": 3}
    assert bus.rejected["proc"] == 3 and "rejecting process 5" in said[-1]


def test_the_bus_closes_its_session_even_when_undeclaring_fails() -> None:
    class Broken(Pub):
        def undeclare(self) -> None:
            raise RuntimeError("already gone")

    class Closing(FakeSession):
        closed = False

        def close(self) -> None:
            self.closed = True

    bus, _, _ = _bus()
    z = Closing()
    bus.attach(z, Broken(), Pub())
    with pytest.raises(RuntimeError, match="already gone"):
        bus.close()
    assert z.closed and not bus.is_open
    bus.close()  # idempotent


# -- the roster -----------------------------------------------------------------------------------
def test_the_roster_knows_who_is_owed_and_who_speaks_for_a_process() -> None:
    bus, _, _ = _bus()
    r = _roster(bus)
    assert r.covered() and r.barrier() == [0, 5, 9] and r.hosted() == list(range(10))
    assert r.is_from({"instance": INSTANCES[5]}, 5) and not r.is_from({"instance": INSTANCES[0]}, 5)
    assert not r.is_from({"instance": INSTANCES[5]}, 7)  # no such process
    r[9].down = True
    r[5].alive = False
    assert r.barrier() == [0] and not r.covered()
    r[0].status = {"sync": {"windows": 7}}
    assert r.window_seen(3) == 7 and r.window_seen(9) == 9
    r.went()
    assert r.proc_of.tolist() == [0] * 5 + [5] * 4 + [9]


# -- the join -------------------------------------------------------------------------------------
def test_the_join_admits_the_first_process_for_its_agents_and_rejects_the_others() -> None:
    bus, ctl, said = _bus()
    r = Roster(10, bus.batch_channel)
    j = Join(_plan(), bus, r, said.append)
    j.take(("hello", KEYS.hello(0), _hello(0, [0, 1, 2, 3, 4], INSTANCES[0]), 0.0), started=False)
    assert 0 in r and r[0].instance == INSTANCES[0] and r[0].agents == [0, 1, 2, 3, 4] and r[0].pid == 100
    j.take(("hello", KEYS.hello(0), _hello(0, [0, 1], "bb" * 8), 0.0), started=False)  # another, same id
    j.take(("hello", KEYS.hello(5), _hello(5, [5, 6], INSTANCES[5], protocol=P.PROTOCOL + 1), 0.0),
           started=False)
    j.take(("hello", KEYS.hello(9), _hello(9, [9], INSTANCES[9]), 0.0), started=True)
    reasons = [(m["proc"], m["reason"]) for m in _sent(ctl)]
    assert [p for p, _ in reasons] == [0, 5, 9] and "hosted by another process" in reasons[0][1]
    assert "protocol" in reasons[1][1] and reasons[2][1] == "the run has started"
    assert sorted(r.procs) == [0] and r[0].instance == INSTANCES[0] and bus.rejected == {"proc": 3}
    ready = P.seal_msg(A.channel("hello", KEYS.hello(0)), {"type": "ready", "proc": 0, "instance": INSTANCES[0]})
    j.take(("hello", KEYS.hello(0), ready, 0.0), started=True)
    assert r[0].ready
    error = P.seal_msg(A.channel("hello", KEYS.hello(0)),
                       {"type": "error", "proc": 0, "instance": INSTANCES[0], "message": "boom"})
    with pytest.raises(P.DeployError, match="agent process 0 failed: boom"):
        j.take(("hello", KEYS.hello(0), error, 0.0), started=True)


def test_the_join_loses_a_process_whose_token_is_gone_only_once_none_is_left() -> None:
    bus, _, said = _bus(left={KEYS.alive("proc/5")})
    r = _roster(bus)
    j = Join(_plan(), bus, r, said.append)
    j.take(("live", KEYS.alive("proc/5"), b"-", 0.0), started=True)  # a token is still there: a hint
    assert bus.rejected == {"liveliness": 1}
    with pytest.raises(P.DeployError, match=r"agent process 0 .* went away before the run started"):
        j.take(("live", KEYS.alive("proc/0"), b"-", 0.0), started=True)


def test_the_start_message_is_one_the_processes_take() -> None:
    bus, ctl, _ = _bus()
    plan = _plan(faults=CRASH)
    bus.send(start_msg(plan, _roster(bus)))
    (msg,) = _sent(ctl)
    assert msg["procs"] == {"0": [0, 1, 2, 3, 4], "5": [5, 6, 7, 8], "9": [9]}
    assert (msg["crashes"], msg["restarts"], msg["timeout_s"]) == ({"9": 2}, {"9": 4}, 2 * plan.timeout_s + 5.0)


# -- the windows ----------------------------------------------------------------------------------
class Logged(list[int]):
    def __call__(self, w: int) -> None:
        self.append(w)


def _windows(plan: Plan, log: WindowLog | None = None) -> tuple[Windows, Roster, Bus, Logged]:
    bus, _, _ = _bus()
    r = _roster(bus)
    r.went()
    logged = Logged()
    return Windows(plan, bus.run_hash, r, bus.rejected, log, logged), r, bus, logged


def test_a_window_is_logged_once_every_process_of_the_barrier_sent_its_batch() -> None:
    plan = _plan(faults=CRASH)
    log = WindowLog()
    w, r, bus, logged = _windows(plan, log)
    w.batch(KEYS.win(0), _batch(r, 0, 0, plan))
    w.batch(KEYS.win(5), _batch(r, 5, 0, plan))
    assert w.window == 0 and logged == []  # process 9's is owed
    w.batch(KEYS.win(0), _batch(r, 0, 1, plan))  # the next window's comes early: filed
    w.batch(KEYS.win(9), _batch(r, 9, 0, plan))
    assert w.window == 1 and logged == [0] and list(w.pending) == [1]
    r[9].down = True  # out of the barrier
    w.batch(KEYS.win(5), _batch(r, 5, 1, plan))
    assert w.window == 2 and logged == [0, 1] and bus.rejected == {}
    assert len(log.index(2)) == 2 and all(len(a) for a in log.read(log.index(2)))  # back window 4 is ahead
    w.halt()
    w.batch(KEYS.win(0), _batch(r, 0, 2, plan))
    w.batch(KEYS.win(5), _batch(r, 5, 2, plan))
    assert w.window == 2  # halted: nothing more is logged
    log.close()


def test_a_batch_that_does_not_fit_is_dropped_and_counted() -> None:
    plan = _plan()
    w, r, bus, logged = _windows(plan)
    good = _batch(r, 0, 0, plan)
    w.batch(KEYS.win(0), good)
    w.batch(KEYS.win(0), good)  # the same again: taken already, not counted
    assert bus.rejected == {}
    w.batch(KEYS.win(5), _batch(r, 0, 1, plan))  # process 0's tag on process 5's key
    broken = bytearray(_batch(r, 5, 1, plan))
    broken[-1] ^= 1
    w.batch(KEYS.win(5), bytes(broken))  # its tag broken
    ch = r[5].batch_ch
    assert ch is not None
    w.batch(KEYS.win(5), ch.seal(wire.encode_batch(np.zeros((0, wire.ROW_WIDTH)), wire.run_hash(RUN), 5, 1,
                                                   0, 1)))  # window 1 with window 0's span
    assert bus.rejected == {"mac": 2, "window": 1}, bus.rejected
    forged = np.zeros((1, wire.ROW_WIDTH))
    forged[0, 0] = forged[0, wire.ORIGIN] = 9  # an agent of another process
    w.batch(KEYS.win(5), _batch(r, 5, 0, plan, forged))
    assert 5 not in w.pending.get(0, {}) and set(bus.rejected) - {"mac", "window"}, bus.rejected
    r[9].alive = False
    w.batch(KEYS.win(9), _batch(r, 9, 0, plan))  # declared lost: its late batch no longer counts
    assert 9 not in w.pending.get(0, {}) and logged == []


def test_the_progress_tick_is_the_log_or_the_statuses_whichever_is_further() -> None:
    plan = _plan()
    w, _, _, _ = _windows(plan)
    assert w.progress_tick() == 0
    w.saw_tick(3)
    w.saw_tick(2)
    assert w.progress_tick() == 3
    w.saw_tick(99)
    assert w.progress_tick() == plan.total_ticks


# -- the replay -----------------------------------------------------------------------------------
class Spawned(list[tuple[int, list[int], int]]):
    def __call__(self, p: int, agents: list[int], life: int) -> None:
        self.append((p, agents, life))


def test_a_crashing_process_dies_after_its_die_window_and_a_new_life_is_asked_for_at_its_death() -> None:
    plan = _plan(faults=CRASH)
    log = WindowLog()
    w, r, bus, _ = _windows(plan, log)
    said: list[str] = []
    rp = Replay(plan, bus, r, w, log, bus.clock, lambda: start_msg(plan, r), said.append)
    rp.spawn = spawned = Spawned()
    rp.logged(1)
    assert rp.events == [] and not r[9].down
    rp.logged(2)  # its die window
    assert r[9].down and r[9].dying == 0 and [e["event"] for e in rp.events] == ["crash"]
    rp.logged(3)  # window 4 is its back window: its new life is due, once the dying one is gone
    assert not r[9].down and r[9].restart_due and spawned == []
    rp.died(9, 0)
    assert [e["event"] for e in rp.events] == ["crash", "died", "restart"]
    assert spawned == [(9, [9], 1)] and r[9].life == 1 and r[9].restarting and r[9].instance is None
    log.close()


def test_a_new_life_is_sent_its_start_and_the_log_once_and_only_its_own() -> None:
    plan = _plan(faults=CRASH)
    log = WindowLog()
    w, r, bus, _ = _windows(plan, log)
    rp = Replay(plan, bus, r, w, log, bus.clock, lambda: start_msg(plan, r), lambda _: None)
    ctl, replays = Pub(), FakeSession()
    bus.attach(replays, ctl, Pub())
    for win in range(2):
        for p in (0, 5, 9):
            w.batch(KEYS.win(p), _batch(r, p, win, plan))
    rp.ask_new_life(plan.crash_of(9), r[9], 2)
    new = {"type": "hello", "proc": 9, "instance": "b9" * 8, "life": 1, "agents": [9], "protocol": P.PROTOCOL,
           "pid": 1, "host": "h"}
    rp.new_life(9, new)
    rp.new_life(9, new)  # again at once: not sent again
    rp.new_life(9, {**new, "instance": "c9" * 8})  # another instance for the same life
    rp.new_life(9, {**new, "life": 2})  # a life not asked for
    msgs = _sent(ctl)
    assert [m["type"] for m in msgs] == ["restart", "reject"]
    assert (msgs[0]["proc"], msgs[0]["life"], msgs[0]["resume_window"]) == (9, 1, 2)
    (pub,) = replays.pubs
    assert len(pub.puts) == msgs[0]["replay_chunks"] >= 1
    chunk = A.channel("replay", KEYS.replay(9), "b9" * 8).open(pub.puts[0])
    assert chunk is not None
    from cosim.deploy import crashes

    unpacked = crashes.unpack_replay(chunk)
    assert unpacked is not None and len(unpacked[2]) == 2  # windows 0 and 1, as logged
    assert r[9].instance == "b9" * 8 and bus.rejected == {"proc": 1, "control": 1}, bus.rejected
    log.close()


# -- the liveness ---------------------------------------------------------------------------------
class Stand:
    """What liveness asks of the windows and of the replay, kept."""

    def __init__(self) -> None:
        self.calls: list[tuple[Any, ...]] = []

    window = 0  #: the window being logged

    def progress_tick(self) -> int:
        return 3

    def advance(self) -> None:
        self.calls.append(("advance",))

    def halt(self) -> None:
        self.calls.append(("halt",))

    def died(self, p: int, life: int, how: str = "") -> None:
        self.calls.append(("died", p, life))


def _liveness(*sets: str, left: set[str] | None = None) -> tuple[Liveness, Roster, Bus, Pub, Stand]:
    plan = _plan(*sets)
    bus, ctl, said = _bus(left=left)
    r = _roster(bus)
    stand = Stand()
    return Liveness(plan, bus, r, stand, stand, bus.clock, said.append), r, bus, ctl, stand  # type: ignore[arg-type]


def test_a_silent_process_is_lost_and_with_continue_the_windows_go_on() -> None:
    live, r, _, ctl, stand = _liveness("deploy.on_agent_loss=continue")
    live.check_silence()
    assert live.lost == [] and _sent(ctl) == []
    r[5].last_seen = time.monotonic() - live.plan.timeout_s - 1
    assert live.done() is False  # looked at once: nobody has reported
    live.check_silence()
    assert [(x["proc"], x["tick"]) for x in live.lost] == [(5, 3)] and "no status within" in live.lost[0]["reason"]
    assert not r[5].alive and live.stopped is None and stand.calls == [("advance",)]
    assert [(m["type"], m["proc"]) for m in _sent(ctl)] == [("lost", 5)]
    for p in (0, 9):
        r[p].result = ({}, {})
    assert live.done() is True  # looked at again after the loss: every live process has reported


def test_a_loss_with_stop_stops_the_run_and_loses_a_process_that_is_down() -> None:
    live, r, _, ctl, stand = _liveness()  # deploy.on_agent_loss = "stop" by default
    r[9].down = True
    live.lose(0, "gone")
    assert live.stopped == (live.plan.n_windows, "process 0 lost: gone") and ("halt",) in stand.calls
    assert [x["proc"] for x in live.lost] == [0, 9] and not r[9].alive
    assert [m["type"] for m in _sent(ctl)] == ["lost", "stop", "lost"]
    live.stop("again")
    assert live.stopped[1] == "process 0 lost: gone" and len(_sent(ctl)) == 3  # once


def test_a_token_going_is_a_loss_only_once_none_is_left_and_a_dying_life_dies() -> None:
    live, r, bus, _, stand = _liveness("deploy.on_agent_loss=continue", left={KEYS.alive("proc/5")})
    live.liveliness(KEYS.alive("proc/5"), b"-")
    assert live.lost == [] and bus.rejected == {"liveliness": 1}
    r[9].down, r[9].dying = True, 0
    live.liveliness(KEYS.alive("proc/9"), b"-")
    assert stand.calls == [("died", 9, 0)] and live.lost == []
    live.liveliness(KEYS.alive("proc/0"), b"+")
    assert live.lost == []
    live.liveliness(KEYS.alive("proc/0"), b"-")
    assert [x["proc"] for x in live.lost] == [0] and "none is left on its key" in live.lost[0]["reason"]
    assert stand.calls == [("died", 9, 0), ("advance",)]


def test_a_token_that_goes_before_the_die_window_is_logged_is_the_planned_death() -> None:
    """The coordinator may lag the processes by windows: the token of a process with a crash
    ahead can go (none left) before the coordinator logs its die window. That is its
    planned death once the window is logged (then its new life is asked for), not a loss;
    the token of a process with no crash ahead going is a loss."""
    plan = _plan("deploy.on_agent_loss=continue", faults=CRASH)
    log = WindowLog()
    w, r, bus, _ = _windows(plan, log)
    said: list[str] = []
    rp = Replay(plan, bus, r, w, log, bus.clock, lambda: start_msg(plan, r), said.append)
    rp.spawn = spawned = Spawned()
    live = Liveness(plan, bus, r, w, rp, bus.clock, said.append)
    assert w.window == 0 and plan.crash_of(9).die_window == 2
    live.liveliness(KEYS.alive("proc/9"), b"-")  # its process died after window 2; the log is at window 0
    assert live.lost == [] and r[9].token_went and rp.events == []
    rp.logged(0)
    rp.logged(1)
    assert rp.events == [] and r[9].token_went
    rp.logged(2)  # its die window: it has died
    assert [e["event"] for e in rp.events] == ["crash", "died"] and not r[9].token_went and r[9].dying is None
    rp.logged(3)  # window 4 is its back window: its new life is asked for at once
    assert [e["event"] for e in rp.events] == ["crash", "died", "restart"] and spawned == [(9, [9], 1)]
    assert live.lost == []
    live.liveliness(KEYS.alive("proc/0"), b"-")
    assert [x["proc"] for x in live.lost] == [0]
    log.close()


def _result(p: int, instance: str, **over: Any) -> bytes:
    meta = {"type": "result", "proc": p, "instance": instance, "agents": PROCS[p], "complete": True,
            "end_tick": 5, "wall_s": 1.0, "sim_wall_s": 1.0, "summary": {}, "in_flight": 0, "sync": {}, **over}
    return P.pack_result(A.channel("result", KEYS.result(p)), meta, {"t": np.zeros(1)})


def test_results_are_taken_once_from_the_admitted_instance_and_bound_the_stop() -> None:
    live, r, bus, ctl, _ = _liveness()
    live.result(KEYS.result(5), _result(5, "ff" * 8))  # not the instance admitted as process 5
    assert r[5].result is None and bus.rejected == {"result": 1}
    assert not live.all_reported()
    live.stop("interrupted")
    live.result(KEYS.result(5), _result(5, INSTANCES[5], complete=False, end_tick=2))
    live.result(KEYS.result(5), _result(5, INSTANCES[5], end_tick=5))  # again: acknowledged, not taken
    assert r[5].result is not None and r[5].result[0]["end_tick"] == 2
    assert live.stopped == (1, "interrupted")  # process 5 stopped after window 1: the others can too
    assert [(m["type"], m.get("window"), m.get("proc")) for m in _sent(ctl)] == [
        ("stop", live.plan.n_windows, None), ("stop", 1, None), ("ack", None, 5), ("ack", None, 5)]
    for p in (0, 9):
        live.result(KEYS.result(p), _result(p, INSTANCES[p]))
    assert live.all_reported()
    for p in PROCS:
        r[p].alive = False
    with pytest.raises(P.DeployError, match="every agent process is gone"):
        live.all_reported()


# -- the partial outputs --------------------------------------------------------------------------
def _status(tick: int, agents: list[int]) -> dict[str, Any]:
    return {"tick": tick, "agents": [{"id": a, "x": float(a), "y": 1.0, "links": [[a + 1, 2.0, 0.5]]}
                                     for a in agents]}


def test_the_partial_series_holds_the_statuses_on_schedule_of_the_agents_of_their_process(tmp_path: Path) -> None:
    plan = _plan("deploy.status_interval_s=0.002")
    part = Partial(plan, tmp_path, lambda _: None)
    part.keep_sample([0, 1], _status(2, [0, 1, 7]))  # agent 7 is not its process's
    part.keep_sample([5], _status(3, [5]))  # a heartbeat off the schedule
    part.keep_sample([5], _status(4, [5]))
    ts = part.series()
    assert ts["t"].tolist() == [0.002, 0.004]
    assert ts["positions"].shape == (2, 10, 2) and ts["positions"][0, 1].tolist() == [1.0, 1.0]
    assert np.isnan(ts["positions"][0, 7]).all() and np.isnan(ts["positions"][0, 5]).all()
    assert list(zip(ts["link_sample"].tolist(), ts["link_i"].tolist(), ts["link_j"].tolist(), strict=True)) == [
        (0, 0, 1), (0, 1, 2), (1, 5, 6)]
    assert Partial(plan, None, lambda _: None).series()["t"].size == 0



def test_the_partial_series_of_a_team_in_space_has_the_altitudes(tmp_path: Path) -> None:
    """The statuses of a team in space carry each agent's ``z``: the partial positions are (T, n, 3)."""
    pos = [[10.0 * a, 0.0, 30.0 + a] for a in range(10)]
    plan = Plan.of(config.resolve({"scenario": {"name": "custom", "positions": pos, "dimensions": 3}},
                                  ["sim.duration=0.005", "deploy.status_interval_s=0.002"]), RUN)
    part = Partial(plan, tmp_path, lambda _: None)
    st = _status(2, [0, 1])
    for a in st["agents"]:
        a["z"] = 30.0 + a["id"]
    part.keep_sample([0, 1], st)
    ts = part.series()
    assert ts["positions"].shape == (1, 10, 3) and ts["positions"][0, 1].tolist() == [1.0, 1.0, 31.0]
    assert np.isnan(ts["positions"][0, 2:]).all()


def test_the_partial_outputs_say_they_are_incomplete_and_a_failure_stops_them(tmp_path: Path) -> None:
    plan = _plan()
    said: list[str] = []
    part = Partial(plan, tmp_path, said.append)
    assert part.due(time.perf_counter())
    part.write(3, 0.5, {"run_id": RUN})
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert (summary["complete"], summary["partial"], summary["sim_time_s"], summary["deploy"]) == (
        False, True, 3 * plan.dt, {"run_id": RUN})
    assert (tmp_path / "timeseries.npz").exists() and (tmp_path / "config.toml").exists()
    assert not part.due(time.perf_counter())  # just written
    blocked = tmp_path / "file"
    blocked.write_text("")
    bad = Partial(plan, blocked, said.append)  # a file where the folder should be
    bad.write(3, 0.5, {})
    assert bad.failed and not bad.due(time.perf_counter() + 100) and "could not write" in said[-1]


# -- the statuses ---------------------------------------------------------------------------------
def _status_msg(p: int, beat: int, tick: int, **sync: float) -> bytes:
    msg = {"type": "status", "proc": p, "instance": INSTANCES[p], "beat": beat, "tick": tick, "t": tick * 1e-3,
           "total_ticks": 5, "agents": [{"id": a, "x": 0.0, "y": 0.0, "vx": 0.0, "vy": 0.0, "links": []}
                                        for a in PROCS[p]], "packets": {}, "sync": sync, "in_flight": 0}
    return P.seal_msg(A.channel("status", KEYS.status(p)), msg)


def test_a_status_is_taken_only_if_newer_and_a_slow_process_is_warned_of_once(tmp_path: Path) -> None:
    cfg = config.resolve({}, ["sim.duration=0.005", "deploy.status_interval_s=0.002"])
    plan = Plan.of(cfg, RUN, realtime=1.0)
    bus, _, said = _bus()
    r = _roster(bus)
    w = Windows(plan, bus.run_hash, r, bus.rejected, None, lambda _: None)
    part = Partial(plan, tmp_path, said.append)
    st = Statuses(plan, bus, r, w, part, said.append)
    heard: list[tuple[int, int]] = []
    st.on_status = lambda p, msg: heard.append((p, msg["beat"]))
    st.take(KEYS.status(5), _status_msg(5, 1, 2, slow=0.5))
    st.take(KEYS.status(5), _status_msg(5, 1, 4, slow=0.5))  # the same beat again: a replay
    st.take(KEYS.status(5), _status_msg(5, 2, 4, slow=0.5))
    st.take(KEYS.status(0), _status_msg(5, 3, 4))  # process 5's status on process 0's key
    assert heard == [(5, 1), (5, 2)] and r[5].status_beat == 2 and w.progress_tick() == 4
    assert bus.rejected == {"seq": 1, "mac": 1}, bus.rejected
    assert [x for x in said if "cannot keep real time" in x] == [said[0]] and "process 5" in said[0]
    assert part.series()["t"].tolist() == [0.002, 0.004]


# -- the gathering --------------------------------------------------------------------------------
def test_the_gathering_needs_a_result_and_says_who_reported() -> None:
    plan = _plan()
    bus, _, _ = _bus()
    r = _roster(bus)
    parts = [({"proc": 5, "sync": {"windows": 4}, "summary": {"external": {"9": {"accepted": 1}}}}, {}),
             ({"proc": 0, "sync": {"windows": 5}, "summary": {}}, {})]
    d = deploy_summary(plan, r, parts, lost=[], rejected={"mac": 2}, cpu_s=0.5, startup_s=1.0, crashes=[])
    assert (d["windows"], d["reported"], d["sync"]["0"], d["external"]) == (5, [0, 5], {"windows": 5},
                                                                            {"9": {"accepted": 1}})
    assert d["assignment"] == {"0": [0, 1, 2, 3, 4], "5": [5, 6, 7, 8], "9": [9]} and d["rejected_by_coordinator"] == {
        "mac": 2}
    with pytest.raises(P.DeployError, match="no agent process reported results"):
        merged(plan, [], None, {}, d)


# -- the wiring -----------------------------------------------------------------------------------
def test_what_the_commands_set_on_a_coordinator_reaches_its_parts(tmp_path: Path) -> None:
    """``cosim deploy`` and ``cosim coordinator`` set the outputs folder, the secret file,
    the spawner and the live hook on a coordinator already made: each reaches the part
    that uses it."""
    from cosim.deploy.coordinator import Coordinator

    c = Coordinator(config.resolve({"faults": CRASH}, ["sim.duration=0.005"]), RUN, SPEC, secret=SECRET)
    assert c.out is None and not c.partial.due(time.perf_counter())
    c.out = tmp_path
    c.secret_file = "s"
    c.spawn = spawned = Spawned()
    c.on_status = hook = lambda p, msg: None
    assert c.partial.out == tmp_path and c.partial.due(time.perf_counter())
    assert (c.replay.secret_file, c.replay.spawn, c.statuses.on_status) == ("s", spawned, hook)
