"""Crash faults in a deployment (:mod:`cosim.deploy.crashes`): a crashing process dies
after its die window, a new life is asked for, and it is sent the log of the windows
(each as one aggregate of its batches) to replay up to the live window."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from cosim.deploy import crashes
from cosim.deploy.coordinator.bus import Bus, Clock
from cosim.deploy.coordinator.plan import Log, Plan
from cosim.deploy.coordinator.roster import ProcInfo, Roster
from cosim.deploy.coordinator.windows import WindowLog, Windows
from cosim.deploy.crashes import ProcessCrash

#: starts a new life of a process: (process, its agents, life)
Spawn = Callable[[int, list[int], int], None]


class Replay:
    """Follows ``plan``'s crash faults as ``windows`` logs the windows (into ``log``):
    kills, new lives asked for (``spawn``; None: logged for the user to start), their
    replay sent over ``bus``; every step kept in :attr:`events`. ``start_msg()``: the
    ``start`` message a new life is sent."""

    def __init__(self, plan: Plan, bus: Bus, roster: Roster, windows: Windows, log: WindowLog | None,
                 clock: Clock, start_msg: Callable[[], dict[str, Any]], say: Log) -> None:
        self.plan = plan
        self.bus = bus
        self.roster = roster
        self.windows = windows
        self.log = log
        self.clock = clock
        self.start_msg = start_msg
        self.say = say
        self.spawn: Spawn | None = None
        self.secret_file: str | None = None  #: where agent processes read the secret, for the messages
        self.events: list[dict[str, Any]] = []

    def event(self, p: int, event: str, life: int, sim_time_s: float | None = None,
              window: int | None = None) -> None:
        """``crash`` (at the end of ``window`` its process dies), ``died`` (its token went),
        ``restart`` (a new life is asked for, to run live from ``window``)."""
        self.events.append({"proc": p, "event": event, "life": life,
                            "window": self.windows.window if window is None else window,
                            "sim_time_s": sim_time_s, "wall_time_s": self.clock.since_go()})

    def logged(self, w: int) -> None:
        """Once window ``w`` is logged: a crashing process dies now (the others hold its
        batch of its die window), and a new life is asked for at its back window, once
        the dying one is gone."""
        for c in self.plan.crashes:
            info = self.roster.get(c.agent)
            if info is None or not info.alive:
                continue
            if c.die_window == w:
                info.down, info.dying = True, info.life
                self.event(c.agent, "crash", info.life, c.crash_tick * self.plan.dt, w)
                if info.token_went:  # its token went before this window was logged: it has died
                    info.token_went = False
                    self.died(c.agent, info.life, "its liveliness token went before its die window was logged")
            if c.back_window == w + 1:
                info.down = False  # its new life's batch is part of window w + 1
                if info.dying is not None:
                    info.restart_due = True  # asked for when its token goes
                else:
                    self.ask_new_life(c, info, w + 1)

    def ask_new_life(self, c: ProcessCrash, info: ProcInfo, window: int) -> None:
        """Start a new life of ``info``'s process (or say which command to run), to run live from ``window``."""
        startup = self.plan.startup_timeout_s
        info.life += 1
        info.restart_due = False
        info.restarting, info.ready, info.instance, info.batch_ch = True, False, None, None
        info.status_beat = -1  # the new life counts its statuses from 0
        info.deadline = time.monotonic() + startup
        info.replay_sent = 0.0
        self.event(c.agent, "restart", info.life,
                   c.restart_tick * self.plan.dt if c.restart_tick is not None else None, window)
        argv = (f"cosim agent --run-id {self.plan.run_id} --agents {c.agent} --life {info.life}"
                + (f" --secret-file {self.secret_file}" if self.secret_file else ""))
        if self.spawn is not None:
            self.say(f"coordinator: starting a new process for agent {c.agent} (life {info.life})")
            self.spawn(c.agent, list(info.agents), info.life)
        else:
            self.say(f"coordinator: agent {c.agent} needs a new process now: {argv} (with the zenoh "
                     f"flags of the others), within {startup:g} s")

    def died(self, p: int, life: int, how: str = "its liveliness token went") -> None:
        """The planned death of life ``life`` of process ``p``: ``how`` it was seen (its
        token went, and no token is left on its key; or its silence)."""
        info = self.roster[p]
        info.dying = None
        self.event(p, "died", life)
        self.say(f"coordinator: process {p} (life {life}) died as its crash fault says ({how})")
        if info.restart_due:
            self.ask_new_life(self.plan.crash_of(p), info, self.windows.window)

    def new_life(self, p: int, msg: dict[str, Any]) -> None:
        """A new life's hello (send it the start and the log of the windows to replay)
        or ready."""
        life = msg["life"]
        info = self.roster.get(p)
        if info is None or not info.restarting or life != info.life:
            self.bus.count("control")
            return
        if msg["type"] == "ready":
            if self.roster.is_from(msg, p):
                info.ready = True
                info.last_seen = time.monotonic()
            return
        if info.instance is None:
            self.roster.admit(info, msg["instance"])
            info.pid, info.host = msg["pid"], msg["host"]
        if not self.roster.is_from(msg, p):
            self.bus.reject(p, msg, f"another process took life {life} of process {p}")
            return
        if time.monotonic() - info.replay_sent < 2.0:
            return
        info.replay_sent = time.monotonic()
        w = self.windows.window
        index = self.log.index(w) if self.log is not None else []
        groups = crashes.replay_groups([n for _, n in index])
        self.bus.send({**self.start_msg(), "type": "restart", "proc": info.proc, "life": life,
                       "resume_window": w, "replay_chunks": len(groups)})
        self.bus.replay(info.proc, msg["instance"],  # read from disk one chunk at a time
                        (crashes.pack_chunk(i, len(groups), self._read(index[g.start:g.stop]))
                         for i, g in enumerate(groups)))

    def _read(self, entries: list[tuple[int, int]]) -> list[bytes]:
        return self.log.read(entries) if self.log is not None else []
