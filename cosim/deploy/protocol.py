"""Control-plane messages of a deployment, statuses, and the envelope of an agent process's results.

Every message is its body and a tag (:mod:`cosim.net.auth`), checked before the body is
read. A control message's body is a JSON object with a ``type``; each type has its
fields (:data:`SCHEMAS`, cosim/docs/deployment.md), and a message that lacks
one or has one of another type is dropped like a forged one. A result's body is
``b"CZR1"``, a little-endian u32 length, that many bytes of JSON (counters,
timings) and then an uncompressed ``.npz`` archive of the process's recordings.

The decoders here (:func:`open_msg`, :func:`unpack_result`) are total: whatever the
bytes, they return None or what they promise, and never raise.
"""

from __future__ import annotations

import io
import json
import math
import struct
import zipfile
from collections.abc import Callable, Collection
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.net import zsession
from cosim.net.auth import TAG_SIZE, Channel
from cosim.net.zsession import key_id

#: 2: every message authenticated (cosim.net.auth), instances and sessions; 3: the agent processes
#: exchange their batches among themselves (no aggregates), windows by the beacon schedule, heartbeats
PROTOCOL = 3
RESULT_MAGIC = b"CZR1"


class DeployError(RuntimeError):
    """A deployment cannot go on; the message says which wait or check failed."""


class StopRun(Exception):
    """Raised inside the simulation to end it at a window boundary (``tick``).

    SimPy re-raises a process's exception as ``type(e)(*e.args)``: the arguments
    are the constructor's."""

    def __init__(self, tick: int, reason: str) -> None:
        super().__init__(tick, reason)
        self.tick = tick
        self.reason = reason

    def __str__(self) -> str:
        return f"stopped at tick {self.tick}: {self.reason}"


# -- field checks ----------------------------------------------------------------------
Check = Callable[[Any], bool]


def _int(v: Any) -> bool:
    return type(v) is int and -2**63 <= v < 2**63


def _num(v: Any) -> bool:
    return (type(v) is int and -2**63 <= v < 2**63) or (type(v) is float and math.isfinite(v))


def _str(v: Any) -> bool:
    return type(v) is str


def _bool(v: Any) -> bool:
    return type(v) is bool


def _any_dict(v: Any) -> bool:
    return type(v) is dict


def _list(item: Check) -> Check:
    return lambda v: type(v) is list and all(item(x) for x in v)


def _map(value: Check) -> Check:
    """A JSON object whose every value passes ``value``."""
    return lambda v: type(v) is dict and all(value(x) for x in v.values())


def _maybe(check: Check) -> Check:
    return lambda v: v is None or check(v)


def _row(*checks: Check) -> Check:
    return lambda v: type(v) is list and len(v) == len(checks) and all(c(x) for c, x in zip(checks, v, strict=True))


def _obj(required: dict[str, Check], optional: dict[str, Check] | None = None) -> Check:
    opt = optional or {}
    return lambda v: type(v) is dict and all(k in v and c(v[k]) for k, c in required.items()) \
        and all(k not in v or c(v[k]) for k, c in opt.items())


_COUNTERS = _map(lambda v: _num(v) or _map(_num)(v))  # numbers, or objects of numbers
_FROM_PROC = {"proc": _int, "instance": _str}  # every agent process's message: who, which instance
_FROM_COORD = {"session": _str, "seq": _int}  # every control message of the coordinator: its session, in order
_RULE = _obj({"lookahead": _int, "beacon_ticks": _int, "phases": _list(_int), "cap": _int})
_PLAN = {"protocol": _int, "run_id": _str, "cfg": _str, "procs": _map(_list(_int)), "instances": _map(_str),
         "window_ticks": _int, "window_rule": _RULE, "total_ticks": _int, "timeout_s": _num, "status_ticks": _int,
         "realtime": _maybe(_num), "crashes": _map(_int), "restarts": _map(_int)}
_AGENT_STATE = _obj({"id": _int, "x": _num, "y": _num, "vx": _num, "vy": _num,
                     "links": _list(_row(_int, _num, _num))},
                    {"received": _int, "stale": _int, "z": _num, "vz": _num})  # z, vz: a team in space
_LOST = _obj({"proc": _int, "agents": _list(_int), "sim_time_s": _num, "reason": _str})
_LIFE: dict[str, Check] = {"life": _int}

#: type -> (required fields, optional fields) of every message
SCHEMAS: dict[str, tuple[dict[str, Check], dict[str, Check]]] = {
    # agent process -> coordinator, on hello/<proc>
    "hello": ({**_FROM_PROC, "agents": _list(_int), "protocol": _int, "pid": _int, "host": _str}, _LIFE),
    "ready": ({**_FROM_PROC}, _LIFE),
    "error": ({**_FROM_PROC, "message": _str}, _LIFE),
    # coordinator -> agent processes, on ctl
    "start": ({**_FROM_COORD, **_PLAN}, {}),
    "restart": ({**_FROM_COORD, **_PLAN, "proc": _int, "life": _int, "resume_window": _int,
                 "replay_chunks": _int}, {}),
    "go": ({**_FROM_COORD, "t0": _num}, {}),
    "stop": ({**_FROM_COORD, "window": _int, "reason": _str}, {}),
    "lost": ({**_FROM_COORD, "proc": _int, "reason": _str}, {}),
    "reject": ({**_FROM_COORD, "proc": _int, "instance": _str, "reason": _str}, {}),
    "abort": ({**_FROM_COORD, "reason": _str, "to": _list(_str)}, {}),
    "ack": ({**_FROM_COORD, "proc": _int}, {}),
    "hold": ({**_FROM_COORD}, {}),
    # an agent process's status, on status/<proc>
    "status": ({**_FROM_PROC, "beat": _int, "tick": _int, "t": _num, "total_ticks": _int,
                "agents": _list(_AGENT_STATE), "packets": _COUNTERS, "sync": _map(_num), "in_flight": _int}, _LIFE),
    # the coordinator's status, on status/coordinator
    "coordinator": ({"proc": lambda v: v == "coordinator", "session": _str, "beat": _int, "window": _int,
                     "windows": _int, "tick": _int, "total_ticks": _int, "dt": _num, "live": _list(_int),
                     "lost": _list(_LOST), "done": _bool}, {}),
    # the meta of a result envelope, on result/<proc>
    "result": ({**_FROM_PROC, "agents": _list(_int), "complete": _bool, "end_tick": _int, "wall_s": _num,
                "sim_wall_s": _num, "summary": _any_dict, "in_flight": _int, "sync": _map(_num)}, _LIFE),
}
HELLO_TYPES = frozenset({"hello", "ready", "error"})  #: on hello/<proc>
CTL_TYPES = frozenset({"start", "restart", "go", "stop", "lost", "reject", "abort", "ack", "hold"})  #: on ctl


def schema_of(msg: dict[str, Any]) -> str | None:
    """The schema of a message: its type, but ``coordinator`` for the coordinator's status."""
    t = msg.get("type")
    if t == "status" and msg.get("proc") == "coordinator":
        return "coordinator"
    return t if isinstance(t, str) and t in SCHEMAS else None


def valid(msg: Any, schemas: Collection[str]) -> bool:
    """Whether ``msg`` is a message of one of ``schemas`` (:func:`schema_of`) with each of its fields."""
    if type(msg) is not dict:
        return False
    name = schema_of(msg)
    if name is None or name not in schemas:
        return False
    required, optional = SCHEMAS[name]
    return _obj(required, optional)(msg)


# -- encoding and decoding ---------------------------------------------------------
def dumps(msg: dict[str, Any]) -> bytes:
    """A message's JSON body."""
    return json.dumps(msg, separators=(",", ":"), allow_nan=False).encode()


def seal_msg(ch: Channel, msg: dict[str, Any]) -> bytes:
    """A message as it goes on the wire: its JSON and its tag."""
    return ch.seal(dumps(msg))


def agent_state(a: Any) -> dict[str, Any]:
    """One hosted agent's entry of a status message (``_AGENT_STATE``): its position (m) and
    velocity (m/s), with the altitude in a team in space, its links and its counters."""
    space = {"z": float(a.position[2]), "vz": float(a.velocity[2])} if a.dims == 3 else {}
    return {"id": a.id, "x": float(a.position[0]), "y": float(a.position[1]),
            "vx": float(a.velocity[0]), "vy": float(a.velocity[1]), **space,
            "links": [[int(r[0]), float(r[1]), float(r[2])] for r in a.links().tolist()],
            **a.counters()}


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number")


def _json(b: bytes) -> Any:
    """The JSON value of ``b``, or None (never raises: not UTF-8, not JSON, NaN,
    too deep, a number too long to read)."""
    try:
        return json.loads(b.decode(), parse_constant=_no_constant)
    except (ValueError, RecursionError):  # UnicodeDecodeError, JSONDecodeError and int digits are ValueErrors
        return None


def open_msg(ch: Channel | None, payload: bytes, schemas: Collection[str],
             rejected: dict[str, int] | None = None, came_on: str | None = None) -> dict[str, Any] | None:
    """The message in ``payload`` if its tag checks on channel ``ch`` (for the key
    ``came_on`` it came on, if given: see :meth:`cosim.net.auth.Channel.open`) and it is
    one of ``schemas`` with every field of its schema; else None, counted into
    ``rejected`` (``mac``, or ``control`` for a body that is not such a message). The tag
    first: nothing of an unauthenticated payload is parsed. ``ch`` None: the tag is cut
    off unchecked (what an observer without the secret can do; never for acting on)."""
    body = ch.open(payload, came_on) if ch is not None else \
        (payload[:-TAG_SIZE] if len(payload) >= TAG_SIZE else None)
    if body is None:
        _count(rejected, "mac")
        return None
    msg = _json(body)
    if not valid(msg, schemas):
        _count(rejected, "control")
        return None
    return msg


def _count(rejected: dict[str, int] | None, reason: str) -> None:
    if rejected is not None:
        rejected[reason] = rejected.get(reason, 0) + 1


def pack_result(ch: Channel, meta: dict[str, Any], arrays: dict[str, npt.NDArray[Any]]) -> bytes:
    """The result envelope: JSON ``meta`` and the recordings ``arrays`` (uncompressed), sealed."""
    head = dumps(meta)
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    return ch.seal(RESULT_MAGIC + struct.pack("<I", len(head)) + head + buf.getvalue())


def unpack_result(ch: Channel, payload: bytes, rejected: dict[str, int] | None = None, came_on: str | None = None
                  ) -> tuple[dict[str, Any], dict[str, npt.NDArray[Any]]] | None:
    """(meta, arrays) of a result envelope, or None (counted into ``rejected``: ``mac``
    if its tag does not check on ``ch`` for the key ``came_on``, else ``result``) if it is
    malformed: not the magic, a length beyond the end, meta that is not a result's, an
    archive that is not an uncompressed zip of ``.npy`` arrays (no pickles) no larger
    than itself."""
    body = ch.open(payload, came_on)
    if body is None:
        _count(rejected, "mac")
        return None
    got = _unpack_body(body)
    if got is None:
        _count(rejected, "result")
    return got


def _unpack_body(body: bytes) -> tuple[dict[str, Any], dict[str, npt.NDArray[Any]]] | None:
    if len(body) < 8 or body[:4] != RESULT_MAGIC:
        return None
    (n,) = struct.unpack_from("<I", body, 4)
    if 8 + n > len(body):
        return None
    meta = _json(body[8:8 + n])
    if not valid(meta, ("result",)):
        return None
    archive = body[8 + n:]
    try:
        with zipfile.ZipFile(io.BytesIO(archive)) as zf:
            infos = zf.infolist()
            if any(i.compress_type != zipfile.ZIP_STORED for i in infos) \
                    or sum(i.file_size for i in infos) > len(archive):
                return None  # np.savez does not compress: no archive bomb
        with np.load(io.BytesIO(archive), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception:  # network bytes: zipfile, zlib and numpy's format reader may raise anything
        return None
    return meta, arrays


def proc_of_key(key: str) -> int | None:
    """The process id at the end of a key expression (``.../<p>``), spelled as the keys
    spell it (:func:`cosim.net.zsession.key_id`: ``.../00`` is no process's key), or None."""
    return key_id(key.rsplit("/", 1)[-1])


def proc_life_of_key(key: str) -> tuple[int | None, int]:
    """(process, life) of a token ``.../alive/proc/<p>`` (life 0) or ``.../alive/proc/<p>/<life>``
    (life 1 and up), spelled exactly so (no leading zeros, no ``/0`` for life 0); (None, 0)
    for any other key."""
    _, sep, tail = key.partition("/alive/proc/")
    parts = tail.split("/")
    ids = [i for i in map(key_id, parts) if i is not None]
    if not sep or len(ids) != len(parts) or len(ids) > 2 or ids[1:] == [0]:
        return None, 0
    return ids[0], ids[1] if len(ids) == 2 else 0


def token_gone(session: Any, key: str, rejected: dict[str, int]) -> bool:
    """Whether a liveliness token's going on ``key`` (a hint, which anyone can give: an
    outsider's token on that key undeclared) is a loss: only if zenoh says that no token
    is left on exactly that key (:func:`cosim.net.zsession.token_declared`). A token still
    there, or no answer, refutes nothing but the hint: counted (``liveliness``), and the
    authenticated silence bound (``deploy.timeout_s``) decides."""
    if zsession.token_declared(session, key) is False:
        return True
    _count(rejected, "liveliness")
    return False
