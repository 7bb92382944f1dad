"""Every decoder of bytes that arrive over the network is total: random bytes,
random bodies under a valid tag, and real messages with fields changed or cut give
None (or a counted rejection), never an exception; and the tag is checked first."""

from __future__ import annotations

import io
import json
import struct
import zipfile
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim import config
from cosim.cli.watch import View
from cosim.deploy import crashes
from cosim.deploy import protocol as P
from cosim.deploy.control import ControlReader
from cosim.deploy.coordinator import Coordinator, proc_life_of_key, proc_of_key
from cosim.net import auth, wire, zsession
from tests.zenoh.zhelpers import FakeSession

RUN = "fuzz"
KEYS = zsession.Keys(RUN)
SECRET = bytes(range(32))
A = auth.RunAuth(SECRET, RUN)
SETTINGS = settings(max_examples=300, suppress_health_check=[HealthCheck.too_slow], deadline=None)

json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=8),
    lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=8), c, max_size=4), max_leaves=12)

_AGENT = {"id": 0, "x": 1.0, "y": -2.0, "vx": 0.1, "vy": 0.0, "links": [[1, 5.0, 0.01]], "received": 3,
          "stale": 0}
_PLAN = {"protocol": P.PROTOCOL, "run_id": RUN, "cfg": "[sim]\nduration = 0.1\n", "procs": {"0": [0, 1]},
         "instances": {"0": "ab" * 8}, "window_ticks": 1, "total_ticks": 100, "timeout_s": 25.0,
         "window_rule": {"lookahead": 1, "beacon_ticks": 1, "phases": [], "cap": 0},
         "status_ticks": 100, "realtime": None, "crashes": {}, "restarts": {}}
_C = {"session": "cd" * 8, "seq": 7}
_I = {"proc": 0, "instance": "ab" * 8}
#: one valid message of every schema
EXAMPLES: dict[str, dict[str, Any]] = {
    "hello": {"type": "hello", **_I, "agents": [0, 1], "protocol": P.PROTOCOL, "pid": 12, "host": "h"},
    "ready": {"type": "ready", **_I},
    "error": {"type": "error", **_I, "message": "it failed", "life": 1},
    "start": {"type": "start", **_C, **_PLAN},
    "restart": {"type": "restart", **_C, **_PLAN, "proc": 0, "life": 1, "resume_window": 3, "replay_chunks": 1},
    "go": {"type": "go", **_C, "t0": 1.5e9},
    "stop": {"type": "stop", **_C, "window": 4, "reason": "r"},
    "lost": {"type": "lost", **_C, "proc": 5, "reason": "r"},
    "reject": {"type": "reject", **_C, "proc": 0, "instance": "ef" * 8, "reason": "r"},
    "abort": {"type": "abort", **_C, "reason": "r", "to": ["ab" * 8]},
    "ack": {"type": "ack", **_C, "proc": 0},
    "hold": {"type": "hold", **_C},
    "status": {"type": "status", **_I, "beat": 4, "tick": 100, "t": 0.1, "total_ticks": 300, "agents": [_AGENT],
               "packets": {"sent": 4, "lost_by_cause": {"fading": 1}}, "sync": {"windows": 3, "wait_s": 0.1},
               "in_flight": 0},
    "coordinator": {"type": "status", "proc": "coordinator", "session": "cd" * 8, "beat": 9, "window": 3, "windows": 300,
                    "tick": 3, "total_ticks": 300, "dt": 1e-3, "live": [0, 5],
                    "lost": [{"proc": 5, "agents": [5], "sim_time_s": 0.1, "reason": "r", "tick": 100}],
                    "done": False},
    "result": {"type": "result", **_I, "agents": [0, 1], "complete": True, "end_tick": 300, "wall_s": 1.0,
               "sim_wall_s": 0.5, "summary": {"seed": 1}, "in_flight": 0, "sync": {"windows": 300}},
}


def test_every_schema_has_an_example_that_passes_and_only_its_own() -> None:
    assert set(EXAMPLES) == set(P.SCHEMAS)
    for name, msg in EXAMPLES.items():
        assert P.valid(msg, (name,)), name
        assert not P.valid(msg, set(P.SCHEMAS) - {name}), name
    ch = A.channel("ctl", KEYS.ctl)
    assert P.open_msg(ch, P.seal_msg(ch, EXAMPLES["go"]), P.CTL_TYPES) == EXAMPLES["go"]


def _mutations() -> st.SearchStrategy[tuple[str, dict[str, Any]]]:
    """A valid message with one field removed, or set to a random JSON value, or an extra field."""
    def mutate(name: str, how: int, value: Any) -> tuple[str, dict[str, Any]]:
        msg = json.loads(json.dumps(EXAMPLES[name]))
        fields = sorted(msg)
        f = fields[how % len(fields)]
        if how % 3 == 0:
            del msg[f]
        elif how % 3 == 1:
            msg[f] = value
        else:
            msg[f"extra{how}"] = value
        return name, msg
    return st.builds(mutate, st.sampled_from(sorted(EXAMPLES)), st.integers(0, 1000), json_values)


@SETTINGS
@given(_mutations())
def test_control_decoders_take_only_whole_messages(case: tuple[str, dict[str, Any]]) -> None:
    name, msg = case
    ch = A.channel("hello", KEYS.hello(0))
    rej: dict[str, int] = {}
    got = P.open_msg(ch, P.seal_msg(ch, msg), (name,), rej)
    assert got is None or P.valid(got, (name,))
    assert (got is None) == (rej == {"control": 1})


@SETTINGS
@given(st.binary(max_size=300), json_values, st.sampled_from(sorted(EXAMPLES)))
def test_control_decoders_never_raise(raw: bytes, value: Any, name: str) -> None:
    ch = A.channel("ctl", KEYS.ctl)
    rej: dict[str, int] = {}
    assert P.open_msg(ch, raw, (name,), rej) is None and rej == {"mac": 1}  # no tag: nothing parsed
    for body in (raw, json.dumps(value).encode(), b"[" * 5000, b'{"type": "go", "t0": ' + b"9" * 5000 + b"}",
                 b'{"type": "go", "t0": NaN, "session": "s", "seq": 1}'):
        rej = {}
        got = P.open_msg(ch, ch.seal(body), (name,), rej)
        assert got is None or P.valid(got, (name,))
        assert got is not None or rej == {"control": 1}
        assert P.open_msg(None, ch.seal(body), (name,)) == got  # unverified: the same parse


def test_a_tag_of_another_key_run_or_binding_does_not_check() -> None:
    body = P.dumps(EXAMPLES["go"])
    sealed = A.channel("ctl", KEYS.ctl).seal(body)
    for other in (A.channel("ctl", KEYS.win(0)), A.channel("hello", KEYS.ctl), A.channel("ctl", KEYS.ctl, "x"),
                  auth.RunAuth(SECRET, "fuzz2").channel("ctl", zsession.Keys("fuzz2").ctl),
                  auth.RunAuth(bytes(32), RUN).channel("ctl", KEYS.ctl)):
        assert other.open(sealed) is None
    assert A.channel("ctl", KEYS.ctl).open(sealed) == body
    b = bytearray(sealed)
    for i in range(len(b)):  # any flipped bit, in the body or the tag
        b[i] ^= 1 << (i % 8)
        assert A.channel("ctl", KEYS.ctl).open(bytes(b)) is None
        b[i] ^= 1 << (i % 8)


# -- result envelopes -----------------------------------------------------------------
_RCH = A.channel("result", KEYS.result(0))
_REAL = P.pack_result(_RCH, EXAMPLES["result"], {"t": np.arange(3.0), "positions": np.zeros((3, 2, 2))})


def _envelope(meta: bytes, archive: bytes) -> bytes:
    return _RCH.seal(P.RESULT_MAGIC + struct.pack("<I", len(meta)) + meta + archive)


def test_a_real_result_envelope_round_trips() -> None:
    got = P.unpack_result(_RCH, _REAL)
    assert got is not None and got[0] == EXAMPLES["result"] and np.array_equal(got[1]["t"], np.arange(3.0))


def test_result_archives_that_are_not_plain_npz_are_refused() -> None:
    meta = P.dumps(EXAMPLES["result"])
    buf = io.BytesIO()
    np.savez_compressed(buf, t=np.zeros(10**6))  # 8 MB of zeros in a few kB: an archive bomb
    pickled = io.BytesIO()
    np.save(pickled, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    zipped = io.BytesIO()
    with zipfile.ZipFile(zipped, "w") as z:
        z.writestr("t.npy", pickled.getvalue())
    for archive in (b"PK\x03\x04" + bytes(40), buf.getvalue(), zipped.getvalue(), b""):
        rej: dict[str, int] = {}
        assert P.unpack_result(_RCH, _envelope(meta, archive), rej) is None and rej == {"result": 1}


@SETTINGS
@given(st.binary(max_size=400), json_values, st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255)),
                                                      max_size=6), st.integers(-40, 40))
def test_unpack_result_never_raises(raw: bytes, meta: Any, flips: list[tuple[int, int]], cut: int) -> None:
    rej: dict[str, int] = {}
    assert P.unpack_result(_RCH, raw, rej) is None and rej == {"mac": 1}
    b = bytearray(_REAL[:-auth.TAG_SIZE])
    for pos, val in flips:
        b[pos % len(b)] = val
    b = b[:cut] if cut < 0 else b + bytes(cut)
    head = json.dumps(meta).encode()
    for body in (bytes(b), raw, P.RESULT_MAGIC + struct.pack("<I", len(head)) + head + raw,
                 P.RESULT_MAGIC + struct.pack("<I", len(head)) + head + b"PK\x03\x04" + raw):
        got = P.unpack_result(_RCH, _RCH.seal(body))
        assert got is None or (P.valid(got[0], ("result",)) and isinstance(got[1], dict))


# -- replay chunks ----------------------------------------------------------------------
@SETTINGS
@given(st.binary(max_size=200), st.lists(st.tuples(st.integers(0, 10**4), st.integers(0, 255)), max_size=4))
def test_replay_chunks_never_raise(raw: bytes, flips: list[tuple[int, int]]) -> None:
    ch = A.channel("replay", KEYS.replay(0), "ab" * 8)
    assert ch.open(raw) is None
    real = crashes.pack_replay([b"x" * 40, b"y" * 7, b""], chunk_bytes=50)[0]
    b = bytearray(real)
    for pos, val in flips:
        b[pos % len(b)] = val
    for body in (raw, bytes(b)):
        opened = ch.open(ch.seal(body))
        assert opened == body
        got = crashes.unpack_replay(opened)
        assert got is None or (0 <= got[0] < got[1] and all(isinstance(x, bytes) for x in got[2]))


# -- the agent process's reader of control messages ------------------------------------------
@SETTINGS
@given(st.lists(st.tuples(st.sampled_from(sorted(P.CTL_TYPES)), st.integers(0, 20), st.booleans(),
                          st.binary(max_size=30)), max_size=12))
def test_the_control_reader_takes_only_its_session_in_order(msgs: list[tuple[str, int, bool, bytes]]) -> None:
    ch = A.channel("ctl", KEYS.ctl)
    rej: dict[str, int] = {}
    r = ControlReader(ch, rej)
    r.adopt({"session": "cd" * 8, "seq": 5})
    last = 5
    for t, seq, mine, raw in msgs:
        m = {**EXAMPLES[t], "seq": seq, "session": "cd" * 8 if mine else "00" * 8}
        for payload in (raw, P.seal_msg(ch, m)):
            got = r.read(payload)
            if got is not None:
                assert got["session"] == "cd" * 8 and got["seq"] > last
                last = got["seq"]
    assert set(rej) <= {"mac", "seq", "control"}


# -- what cosim watch reads -----------------------------------------------------------------
def _feed_all(view: View, items: list[tuple[str, str, bytes]]) -> None:
    for tag, key, payload in items:
        view.feed((tag, key, payload, 0.0))
    view.table()  # showing what it took never raises either


_WATCH_KEYS = [KEYS.status(0), KEYS.status(5), KEYS.status("coordinator"), KEYS.status("x"), KEYS.state(3),
               KEYS.state("²"), KEYS.state(10**12), KEYS.root + "/agents/3/other"]


@SETTINGS
@given(st.lists(st.tuples(st.sampled_from(["status", "state"]), st.sampled_from(_WATCH_KEYS),
                          st.binary(max_size=200)), max_size=6),
       st.lists(st.tuples(st.sampled_from(sorted(EXAMPLES)), st.integers(0, 1000), json_values), max_size=4),
       st.booleans())
def test_cosim_watch_never_raises(raw: list[tuple[str, str, bytes]], muts: list[tuple[str, int, Any]],
                                  verified: bool) -> None:
    view = View(RUN, SECRET if verified else None)
    items = list(raw)
    for name, how, value in muts:  # real statuses with a field changed, under a valid tag
        msg = {**EXAMPLES[name], **({"proc": 0} if name == "status" else {})}
        f = sorted(msg)[how % len(msg)]
        msg[f] = value
        key = KEYS.status("coordinator" if name == "coordinator" else 0)
        items.append(("status", key, A.channel("status", key).seal(json.dumps(msg).encode())))
    rec = bytearray(wire.encode_beacon((3.0, 0.0, 1.0, 1e-3, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0), wire.run_hash(RUN)))
    if raw:
        rec[raw[0][2][0] % len(rec) if raw[0][2] else 0] ^= 0xFF
    items.append(("state", KEYS.state(3), A.channel("state", KEYS.state(3)).seal(bytes(rec))))
    _feed_all(view, items)
    assert all(isinstance(v, dict) for v in view.status.values())


def test_cosim_watch_takes_the_states_of_a_team_in_space() -> None:
    """A state record of a run in space (112 bytes, the altitude after the planar record) is
    a state, as a planar one is; one of the other kind, or cut short, is not."""
    run = wire.run_hash(RUN)
    row = (3.0, 0.0, 1.0, 1e-3, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 3.0, np.nan, 40.0, 0.5, 40.0)
    good = wire.encode_beacon(row, run)
    bad_kind = bytes([*good[:3], wire.KIND_BEACON, *good[4:]])
    view = View(RUN, SECRET)
    ch = A.channel("state", KEYS.state(3))
    _feed_all(view, [("state", KEYS.state(3), ch.seal(b)) for b in (good, bad_kind, good[:-8])])
    assert view.states == {3: (1.0, 1e-3, 1.0, 1.0, 0.0, 0.0)} and view.rejected == {"state": 2}

def test_cosim_watch_shows_only_what_is_authentic_with_the_secret() -> None:
    real = ("status", KEYS.status(0), A.channel("status", KEYS.status(0)).seal(P.dumps(EXAMPLES["status"])))
    forged = ("status", KEYS.status(5), auth.RunAuth(bytes(32), RUN).channel("status", KEYS.status(5)).seal(
        P.dumps({**EXAMPLES["status"], "proc": 5})))
    checked, unchecked = View(RUN, SECRET), View(RUN)
    _feed_all(checked, [real, forged])
    _feed_all(unchecked, [real, forged])
    assert sorted(checked.status) == ["0"] and checked.rejected == {"mac": 1}
    assert sorted(unchecked.status) == ["0", "5"]  # without the secret it cannot tell
    from rich.console import Console

    con = Console(width=200, record=True)
    con.print(unchecked.table())
    assert "UNVERIFIED" in con.export_text()
    con = Console(width=200, record=True)
    con.print(checked.table())
    assert "UNVERIFIED" not in con.export_text()


# -- key expressions -------------------------------------------------------------------------
@SETTINGS
@given(st.text(max_size=30))
def test_key_parsers_never_raise(tail: str) -> None:
    for key in (f"{KEYS.root}/win/{tail}", f"{KEYS.root}/alive/proc/{tail}", f"{KEYS.root}/agents/{tail}/state"):
        p = proc_of_key(key)
        assert p is None or int(key.rsplit("/", 1)[-1]) == p >= 0
        q, life = proc_life_of_key(key)
        assert q is None or (q >= 0 and life >= 0)
        s = wire.key_sender(key)
        assert s is None or s >= 0
    assert proc_of_key(f"{KEYS.root}/win/²") is None and wire.key_sender(f"{KEYS.root}/agents/²/state") is None


# -- the coordinator's whole intake ------------------------------------------------------------
class _Pub:
    def __init__(self) -> None:
        self.puts: list[bytes] = []

    def put(self, payload: bytes) -> None:
        self.puts.append(payload)


@pytest.fixture(scope="module")
def coordinator() -> Coordinator:
    cfg = config.resolve({}, ["sim.duration=0.1"])
    spec = zsession.SessionSpec(mode="router", listen=(zsession.loopback(zsession.free_port()),))
    return Coordinator(cfg, RUN, spec, secret=SECRET)


def _batch_of(p: int) -> bytes:
    """Process ``p``'s batch for window 0: a beacon of agents ``p`` and ``p + 1``."""
    rows = np.zeros((2, wire.ROW_WIDTH))
    rows[:, 0] = [p, p + 1]
    if wire.ORIGIN is not None:
        rows[:, wire.ORIGIN] = rows[:, 0]
    return wire.encode_batch(rows, wire.run_hash(RUN), p, 0, 0, 1)


_BATCH = {p: _batch_of(p) for p in (0, 5)}
_TAGS = ["hello", "win", "status", "result", "live", "other"]
_CKEYS = {"hello": [KEYS.hello(0), KEYS.hello(5), KEYS.hello(99), KEYS.hello("x")],
          "win": [KEYS.win(0), KEYS.win(5), KEYS.win("²")], "status": [KEYS.status(0), KEYS.status("coordinator")],
          "result": [KEYS.result(0), KEYS.result(5), KEYS.result(123)],
          "live": [KEYS.alive("proc/0"), KEYS.alive("proc/5/1"), KEYS.alive("proc/x")], "other": [KEYS.ctl]}


def _sealed(c: Coordinator, tag: str, key: str, name: str, how: int, value: Any, raw: bytes) -> bytes:
    """Under a valid tag for ``key``: a real message (a hello, error or ready of one of
    three instances, a status, a result envelope, a batch), one with a field changed,
    or random bytes."""
    p = proc_of_key(key)
    if how % 11:  # mostly a message of a type that belongs on that key
        mine = {"hello": ["hello", "ready", "error"], "status": ["status"], "result": ["result"]}.get(tag, [name])
        name = mine[how // 11 % len(mine)]
    msg = json.loads(json.dumps(EXAMPLES[name]))
    if "instance" in msg:
        msg["instance"] = ["ab" * 8, "ef" * 8, "12" * 8][how % 3]
        msg["proc"] = p if p is not None and how % 2 else msg["proc"]
    if how % 5 == 1:
        msg[sorted(msg)[how % len(msg)]] = value
    body = raw if how % 7 == 3 else json.dumps(msg).encode()
    if tag == "win":
        batch = _BATCH[p if p in _BATCH else 0]
        body = batch if how % 3 == 0 else raw if how % 3 == 1 else batch[:-how % 96 - 1] + raw
        ch = c.procs[p].batch_ch if p in c.procs else None
        return ch.seal(body) if ch is not None else body
    if tag == "result" and name == "result":
        return P.pack_result(A.channel("result", key), msg, {"t": np.zeros(2)})
    return A.channel(tag, key).seal(body)


@SETTINGS
@given(st.lists(st.tuples(st.sampled_from(_TAGS), st.integers(0, 3), st.binary(max_size=120), st.booleans(),
                          st.sampled_from(sorted(EXAMPLES)), st.integers(0, 1000), json_values), max_size=8),
       st.booleans())
def test_the_coordinator_takes_anything_without_raising(coordinator: Coordinator, items: list[Any],
                                                        running: bool) -> None:
    """Random bytes and random messages under a valid tag, on every key the coordinator
    reads, while joining and while running: dropped and counted, or acted on, never raised
    (an authenticated ``error`` of a process that joined ends the join: that is an answer)."""
    from cosim.deploy.coordinator import ProcInfo

    c = coordinator
    c.bus.attach(FakeSession(), _Pub(), _Pub())  # no token anywhere: a token's going is a loss
    c.roster.procs.clear()
    c.rejected.clear()
    c.roster.add(ProcInfo(0, [0, 1, 2, 3, 4]), "ab" * 8)
    c.roster.add(ProcInfo(5, [5, 6, 7, 8, 9]), "ef" * 8)
    c.windows.reset()
    c.liveness.reset()
    c.clock.go = None
    c.roster.proc_of[:] = [0] * 5 + [5] * 5
    for tag, k, raw, sealed, name, how, value in items:
        key = _CKEYS[tag][k % len(_CKEYS[tag])]
        payload = raw
        if sealed:
            payload = _sealed(c, tag, key, name, how, value, raw)
        item = (tag, key, payload, 0.0)
        try:
            if running:
                c._running(item) if tag != "win" else c.windows.batch(key, payload)
            else:
                c.join.take(item, started=False)
        except P.DeployError as e:
            assert "failed" in str(e) or "went away" in str(e), e  # an authenticated error, or a token gone
    assert set(c.rejected) <= set(wire.REASONS)


# -- an agent process's intake: the others' batches, control messages, statuses, tokens ----------
@pytest.fixture(scope="module")
def window_transport() -> Any:
    import queue

    from cosim.config import build
    from cosim.deploy.peers import Peers
    from cosim.deploy.sync import WindowPlan, WindowTransport
    from cosim.net.medium import Medium
    from radios import Radio

    cfg = config.resolve({}, ["sim.duration=0.1"])
    medium = Medium(Radio(build.radio(cfg), 1, 10), 1e-3)
    plan = WindowPlan(proc=0, procs={0: [0, 1, 2, 3, 4], 5: [5, 6, 7, 8, 9]}, window_ticks=1, total_ticks=100,
                      timeout_s=1.0, status_ticks=100)
    peers = Peers(A, KEYS, 0, {0: "ab" * 8, 5: "ef" * 8}, plan.schedule, medium.counters.foreign, {})
    return WindowTransport(medium, FakeSession(), KEYS, plan, queue.SimpleQueue(), 10, 1e-3,
                           batch_ch=A.channel("batch", KEYS.win(0), "ab" * 8), peers=peers,
                           ctl=ControlReader(A.channel("ctl", KEYS.ctl), {}),
                           coord_ch=A.channel("status", KEYS.status("coordinator")))


_AKEYS = {"win": [KEYS.win(5), KEYS.win(0), KEYS.win(7), KEYS.win("x")], "ctl": [KEYS.ctl],
          "coord": [KEYS.status("coordinator")], "live": [KEYS.alive("proc/5"), KEYS.alive("coordinator")],
          "other": [KEYS.state(0)]}


def _agent_payload(tr: Any, tag: str, key: str, k: int, raw: bytes, how: int, flips: list[Any]) -> bytes:
    """Random bytes; or under a valid tag for ``key``: a real batch of process 5 (for
    window 0, 1 or 2, changed or not), a control message or a coordinator status (a
    field changed or not)."""
    if tag == "win":
        head = list(wire.BATCH.unpack_from(_BATCH[5]))
        head[6], head[7], head[8] = how % 3, how % 3, how % 3 + 1
        b = bytearray(wire.BATCH.pack(*head) + _BATCH[5][wire.HEADER_SIZE:])
        for pos, val in flips:
            b[pos % len(b)] = val
        body = bytes(b) if how % 4 else raw
        return raw if how % 5 == 0 else A.channel("batch", key, "ef" * 8).seal(body)
    if tag in ("ctl", "coord"):
        name = sorted(P.CTL_TYPES)[how % len(P.CTL_TYPES)] if tag == "ctl" else "coordinator"
        msg = {**EXAMPLES[name], "session": "cd" * 8, "seq": k + 1, "beat": k + 1} if tag == "coord" else \
            {**EXAMPLES[name], "session": "cd" * 8, "seq": k + 1}
        if how % 2:
            msg[sorted(msg)[how % len(msg)]] = raw.decode("latin-1")
        ch = tr._ctl.ch if tag == "ctl" else tr._coord_ch
        return raw if how % 5 == 0 else P.seal_msg(ch, msg)
    return b"-" if how % 2 else raw


@SETTINGS
@given(st.lists(st.tuples(st.sampled_from(sorted(_AKEYS)), st.integers(0, 3), st.binary(max_size=200),
                          st.integers(0, 1000), st.lists(st.tuples(st.integers(0, 10**4), st.integers(0, 255)),
                                                         max_size=3)), max_size=8))
def test_an_agent_process_takes_anything_without_raising(window_transport: Any, items: list[Any]) -> None:
    """Random bytes, and real batches, control messages and statuses (changed or not)
    under a valid tag: dropped and counted, or taken, never raised (but a valid
    ``abort`` or ``lost`` of this process, or the coordinator's token going, which end
    it on purpose); only batches of this window and the next are kept, only process 5's."""
    tr = window_transport
    tr._ctl.adopt({"session": "cd" * 8, "seq": 0})
    tr._ctl.rejected = tr.medium.counters.foreign
    tr._w, tr._coord_beat = 0, -1
    tr.peers.live, tr.peers._got, tr.peers._last = {0, 5}, {}, {}
    for k, (tag, which, raw, how, flips) in enumerate(items):
        key = _AKEYS[tag][which % len(_AKEYS[tag])]
        payload = _agent_payload(tr, tag, key, k, raw, how, flips)
        try:
            tr._handle((tag, key, payload, 0.0))
        except P.DeployError as e:
            assert "aborted" in str(e) or "evicted" in str(e) or "went away" in str(e), e
    assert set(tr.medium.counters.foreign) <= set(wire.REASONS)
    held = {w: set(got) for w, got in tr.peers._got.items()}
    assert set(held) <= {0, 1} and all(got <= {5} for got in held.values()), held


@pytest.fixture(scope="module")
def zenoh_transport() -> Any:
    from cosim.net.zenoh_transport import ZenohTransport
    from cosim.sim.kernel import Simulation
    from tests.zenoh.zhelpers import with_transport

    cfg = with_transport(config.resolve({}, ["sim.duration=0.1"]), "zenoh")
    medium = Simulation(with_transport(cfg, "inproc")).medium
    tr = ZenohTransport(medium, run_id=RUN,
                        spec=zsession.SessionSpec(mode="peer", listen=(zsession.loopback(zsession.free_port()),)))
    yield tr
    tr.close()


@SETTINGS
@given(st.lists(st.tuples(st.sampled_from([KEYS.state(3), KEYS.state(12), KEYS.state("²"), KEYS.state("x")]),
                          st.binary(max_size=120), st.integers(0, 2),
                          st.lists(st.tuples(st.integers(0, 103), st.integers(0, 255)), max_size=3)),
                max_size=8))
def test_the_one_process_zenoh_transport_takes_anything_without_raising(zenoh_transport: Any,
                                                                       items: list[Any]) -> None:
    tr = zenoh_transport
    real = wire.encode_beacon((3.0, 50.0, 5.0, 5e-3, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0), tr.run)
    for key, raw, how, flips in items:
        b = bytearray(tr._ch[3].seal(real))
        for pos, val in flips:
            b[pos] = val
        payload = [raw, bytes(b), tr._ch[3].seal(raw)][how]  # random, a changed real one, random but tagged
        tr._take(("state", key, payload, 0.0))
    rej = tr.validator.tally(tr.medium.counters)
    before = sum(rej.values())
    rows = tr._decode(5, 6)
    tr._raw.clear()
    assert set(rej) <= set(wire.REASONS) and sum(rej.values()) - before + rows.shape[0] == len(items)
