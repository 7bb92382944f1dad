"""A run as Foxglove channels: what ``run.mcap`` holds and what ``--live`` serves.

Topics (every message stamped with simulated time, ns from the run's start):

* ``/tf`` (``foxglove.FrameTransforms``): each agent's pose, frame ``agent_<id>`` in ``world`` (m;
  ``z`` its altitude in a team in space, 0 in a planar run);
* ``/scene`` (``foxglove.SceneUpdate``): entity ``agents`` (a sphere and a label per agent,
  grey once crashed) and entity ``links`` (per link i -> j, the half segment from i to the
  midpoint, coloured by i's estimated outage of the link: green 0, red >= :data:`OUTAGE_VMAX`);
* ``/links`` (JSON, ``cosim.Links``): per link i -> j: ``r_hat`` and ``spacing`` (m),
  ``outage_est`` and ``outage_true``;
* ``/packets`` (JSON, ``cosim.Packets``): the packet counters (``summary.json`` ``packets``);
* ``/faults`` (JSON, ``cosim.FaultEvent``): each fault event (``summary.json`` ``faults.events``),
  a channel of a run with fault events only, in the recording and on the live server alike.
  Only crash faults have events (the crash, and the restart if any), and when is known
  before the run: :func:`has_fault_events` says it of a configuration, the one rule the
  live server follows; the recording has the channel when the run had an event (an MCAP
  channel is written with its first message), the same runs.

Needs the ``viz`` extra (``foxglove-sdk``); import it only when asked for.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

#: estimated outage drawn fully red (the colour scale runs from 0 to this)
OUTAGE_VMAX = 0.5
OUTAGE_CMAP = "RdYlGn_r"
WORLD = "world"
AGENT_SIZE_M = 6.0

TF, SCENE, LINKS, PACKETS, FAULTS = "/tf", "/scene", "/links", "/packets", "/faults"

_NUM = {"type": ["number", "null"]}

LINKS_SCHEMA: dict[str, Any] = {
    "title": "cosim.Links", "type": "object",
    "description": "Every directed link i -> j (i hears j and counts it a neighbour) at one sample",
    "properties": {
        "t": {"type": "number", "description": "simulated time, s"},
        "links": {"type": "array", "items": {"type": "object", "properties": {
            "i": {"type": "integer", "description": "receiving agent"},
            "j": {"type": "integer", "description": "neighbour"},
            "r_hat": {**_NUM, "description": "i's estimate of the optimal spacing, m"},
            "spacing": {**_NUM, "description": "true spacing, m"},
            "outage_est": {**_NUM, "description": "i's estimated outage of the link"},
            "outage_true": {**_NUM, "description": "P_out at the true spacing"},
        }}},
    },
}

PACKETS_SCHEMA: dict[str, Any] = {
    "title": "cosim.Packets", "type": "object",
    "description": "(packet, receiver) counters: sent + duplicated = delivered + lost + rejected + in_flight",
    "properties": {
        "t": {"type": "number", "description": "simulated time, s"},
        **{k: {"type": "integer"} for k in ("sent", "delivered", "lost", "rejected", "duplicated",
                                            "late", "in_flight", "foreign")},
        **{k: {"type": "object", "additionalProperties": {"type": "integer"}}
           for k in ("lost_by_cause", "rejected_by_reason", "foreign_by_reason")},
    },
}

FAULT_SCHEMA: dict[str, Any] = {
    "title": "cosim.FaultEvent", "type": "object",
    "description": "A fault event (summary.json faults.events)",
    "properties": {
        "t": {"type": "number", "description": "simulated time, s"},
        "fault": {"type": "integer", "description": "index in the configuration's [[faults]]"},
        "kind": {"type": "string"},
        "event": {"type": "string", "description": "crash or restart"},
        "agent": {"type": "integer"},
    },
}


@dataclass(frozen=True)
class Sample:
    """One sample of a run: time ``t`` (s), ``positions`` (agents x 2, or x 3 in space, m, NaN where unknown),
    ``alive`` (agents), ``links`` (k x 6: i, j, r_hat (m), spacing (m), outage_est, outage_true)."""

    t: float
    positions: npt.NDArray[np.float64]
    alive: npt.NDArray[np.bool_]
    links: npt.NDArray[np.float64]


def samples_of(ts: Mapping[str, npt.NDArray[Any]]) -> Iterator[Sample]:
    """The samples of a time series (``timeseries.npz``, see :mod:`cosim.sim.recorder`); a
    partial one (no ``alive``, ``spacing`` or ``outage_true``) gets them from the positions
    (alive where known, spacing from the positions, true outage NaN)."""
    t, pos = ts["t"], ts["positions"]
    alive = ts["alive"] if "alive" in ts else np.isfinite(pos).all(axis=2)
    ls = ts["link_sample"]
    i, j = ts["link_i"], ts["link_j"]
    spacing = ts["spacing"] if "spacing" in ts else np.linalg.norm(pos[ls, i] - pos[ls, j], axis=1)
    true = ts["outage_true"] if "outage_true" in ts else np.full(ls.shape, np.nan)
    rows = np.column_stack([i, j, ts["r_hat"], spacing, ts["outage_est"], true]).astype(np.float64)
    bounds = np.searchsorted(ls, np.arange(len(t) + 1))
    for k in range(len(t)):
        yield Sample(float(t[k]), pos[k], alive[k], rows[bounds[k]:bounds[k + 1]])


def has_fault_events(cfg: Mapping[str, Any]) -> bool:
    """Whether a run of the resolved configuration ``cfg`` has fault events,
    so ``/faults`` among its channels: a crash fault that acts before the horizon (the
    kernel crashes its agent at tick ``ticks(start)``, and a run stops before its last tick,
    :class:`~cosim.config.runspec.TimeGrid`)."""
    from cosim import config, faults

    run = config.spec(cfg)
    g = run.time
    return any(isinstance(f, faults.Crash) and g.ticks(f.start) < g.total_ticks for f in run.faults)


def ns(t: float) -> int:
    """Simulated time ``t`` (s) as integer nanoseconds (the MCAP and WebSocket log time)."""
    return round(t * 1e9)


@functools.cache
def _cmap() -> Any:
    import matplotlib

    return matplotlib.colormaps[OUTAGE_CMAP]


def outage_colours(p: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """RGBA in [0, 1] (k x 4) for estimated outages ``p``: green 0 to red at :data:`OUTAGE_VMAX`
    (NaN: red)."""
    return np.asarray(_cmap()(np.clip(np.nan_to_num(p, nan=OUTAGE_VMAX) / OUTAGE_VMAX, 0, 1)))


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _json(obj: Any) -> bytes:
    """Canonical JSON (sorted keys): the same bytes from a result in memory and from its files."""
    return json.dumps(obj, sort_keys=True, allow_nan=False).encode()


def links_message(s: Sample) -> dict[str, Any]:
    """The ``/links`` message of a sample (non-finite values as null)."""
    return {"t": s.t, "links": [
        {"i": int(r[0]), "j": int(r[1]), "r_hat": _num(r[2]), "spacing": _num(r[3]),
         "outage_est": _num(r[4]), "outage_true": _num(r[5])} for r in s.links.tolist()]}


class Topics:
    """The run's channels on a foxglove ``Context`` (a file writer or a server listens to it);
    ``/faults`` only with ``faults`` (the run has fault events)."""

    def __init__(self, context: Any, faults: bool) -> None:
        import foxglove
        from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel

        self.tf = FrameTransformsChannel(TF, context=context)
        self.scene = SceneUpdateChannel(SCENE, context=context)
        self.links = foxglove.Channel(LINKS, schema=LINKS_SCHEMA, context=context)
        self.packets = foxglove.Channel(PACKETS, schema=PACKETS_SCHEMA, context=context)
        self.faults = foxglove.Channel(FAULTS, schema=FAULT_SCHEMA, context=context) if faults else None
        self.all: tuple[Any, ...] = (self.tf, self.scene, self.links, self.packets,
                                     *([self.faults] if self.faults is not None else []))

    def has_sinks(self) -> bool:
        """Whether anything listens (a file, or a viewer subscribed to a channel)."""
        return any(c.has_sinks() for c in self.all)

    def sample(self, s: Sample) -> None:
        """Log a sample on ``/tf``, ``/scene`` and ``/links``."""
        from foxglove.messages import (
            Color,
            FrameTransform,
            FrameTransforms,
            LinePrimitive,
            LinePrimitiveLineType,
            Point3,
            Pose,
            Quaternion,
            SceneEntity,
            SceneUpdate,
            SpherePrimitive,
            TextPrimitive,
            Timestamp,
            Vector3,
        )

        t_ns = ns(s.t)
        stamp = Timestamp(t_ns // 1_000_000_000, t_ns % 1_000_000_000)
        xy = s.positions
        finite = np.asarray(np.isfinite(xy).all(axis=1), dtype=np.bool_)
        known = np.flatnonzero(finite).tolist()
        if xy.shape[1] == 2:  # a planar run is drawn at z = 0
            xy = np.column_stack([xy, np.zeros(xy.shape[0])])
        self.tf.log(FrameTransforms(transforms=[
            FrameTransform(timestamp=stamp, parent_frame_id=WORLD, child_frame_id=f"agent_{a}",
                           translation=Vector3(x=float(xy[a, 0]), y=float(xy[a, 1]), z=float(xy[a, 2])),
                           rotation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)) for a in known]), log_time=t_ns)
        up = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
        live, dead = Color(r=0.12, g=0.47, b=0.71, a=1.0), Color(r=0.5, g=0.5, b=0.5, a=0.6)
        spheres = [SpherePrimitive(pose=Pose(position=Vector3(x=float(xy[a, 0]), y=float(xy[a, 1]),
                                                              z=float(xy[a, 2])), orientation=up),
                                   size=Vector3(x=AGENT_SIZE_M, y=AGENT_SIZE_M, z=AGENT_SIZE_M),
                                   color=live if s.alive[a] else dead) for a in known]
        texts = [TextPrimitive(pose=Pose(position=Vector3(x=float(xy[a, 0]), y=float(xy[a, 1]),
                                                          z=float(xy[a, 2]) + AGENT_SIZE_M), orientation=up),
                               billboard=True, font_size=14.0, scale_invariant=True,
                               color=Color(r=0.0, g=0.0, b=0.0, a=1.0), text=str(a)) for a in known]
        li, lj = s.links[:, 0].astype(np.int64), s.links[:, 1].astype(np.int64)
        ok = finite[li] & finite[lj]
        start, mid = xy[li[ok]], (xy[li[ok]] + xy[lj[ok]]) / 2
        points, colours = [], []
        for a, m, c in zip(start.tolist(), mid.tolist(), outage_colours(s.links[ok, 4]).tolist(), strict=True):
            points += [Point3(x=a[0], y=a[1], z=a[2]), Point3(x=m[0], y=m[1], z=m[2])]
            col = Color(r=c[0], g=c[1], b=c[2], a=1.0)
            colours += [col, col]
        entities = [
            SceneEntity(timestamp=stamp, frame_id=WORLD, id="agents", spheres=spheres, texts=texts),
            SceneEntity(timestamp=stamp, frame_id=WORLD, id="links", lines=[
                LinePrimitive(type=LinePrimitiveLineType.LineList, thickness=3.0, scale_invariant=True,
                              points=points, colors=colours)] if points else []),
        ]
        self.scene.log(SceneUpdate(entities=entities), log_time=t_ns)
        self.links.log(links_message(s), log_time=t_ns)

    def packet_counters(self, t: float, packets: Mapping[str, Any]) -> None:
        """Log the packet counters at simulated time ``t`` (s)."""
        keep = set(PACKETS_SCHEMA["properties"])
        self.packets.log(_json({"t": t, **{k: v for k, v in packets.items() if k in keep}}), log_time=ns(t))

    def fault(self, event: Mapping[str, Any]) -> None:
        """Log a fault event (its ``t``, s, is the log time), on ``/faults`` if there is one."""
        if self.faults is not None:
            self.faults.log(_json(event), log_time=ns(float(event["t"])))

    def close(self) -> None:
        for c in self.all:
            c.close()
