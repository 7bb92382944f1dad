"""The wire's fixed layouts as tables (offset, size, type, field, unit), for the docs:
``cosim/docs/wire.md`` prints them and a test checks they are what
:mod:`cosim.net.wire` packs."""

from __future__ import annotations

import re
import struct

from cosim.net.auth import TAG_SIZE
from cosim.net.wire import BATCH, BEACON, BEACON_3D, BEACON_3D_DTYPE, BEACON_DTYPE

_UNITS = {"t_send": "s", "x": "m", "y": "m", "vx": "m/s", "vy": "m/s", "tx": "m", "ty": "m", "z": "m", "vz": "m/s",
          "tz": "m",
          "start_tick": "ticks", "end_tick": "ticks", "tick": "ticks", "length": "bytes"}
_HEADER_FIELDS = {
    "batch": ("magic", "version", "kind", "run", "proc", "flags", "window", "start_tick", "end_tick", "count"),
    "aggregate": ("magic", "version", "kind", "run", "parts", "flags", "window", "start_tick", "end_tick",
                  "length"),
}
_STRUCT_TYPES = {"B": "u8", "H": "u16", "I": "u32", "Q": "u64", "d": "f64"}


def describe(kind: str = "beacon") -> list[tuple[int, int, str, str, str]]:
    """(offset, size, type, field, unit) of a message's fixed part, for the docs: the
    beacon message (the record, then its tag), that of a run in space (``beacon3d``), or
    the header of a ``batch`` or an ``aggregate`` (whose tag follows their entries).
    Types: ``u8`` ... ``u64``, ``f64``, and ``u8[16]`` for the tag."""
    if kind == "beacon":
        st, names = BEACON, [n for n in BEACON_DTYPE.names or ()]
    elif kind == "beacon3d":
        st, names = BEACON_3D, [n for n in BEACON_3D_DTYPE.names or ()]
    elif kind in _HEADER_FIELDS:
        st, names = BATCH, list(_HEADER_FIELDS[kind])
    else:
        raise ValueError(f"kind must be beacon, beacon3d, batch or aggregate, got {kind!r}")
    out = []
    off = 0
    codes = "".join(c * int(k or 1) for k, c in re.findall(r"(\d*)([A-Za-z])", st.format))
    for name, c in zip(names, codes, strict=True):
        size = struct.calcsize("<" + c)
        out.append((off, size, _STRUCT_TYPES[c], name, _UNITS.get(name, "")))
        off += size
    if kind in ("beacon", "beacon3d"):
        out.append((off, TAG_SIZE, f"u8[{TAG_SIZE}]", "tag", ""))
    return out
