"""Crash faults in a deployment (:mod:`cosim.deploy.crashes`): a crashing process dies
after its die window, a new life is asked for, and it is sent the log of the windows
(each as one aggregate of its batches) to replay up to the live window."""

from __future__ import annotations

import time
from typing import Any

from cosim.deploy.coordinator.partial import Partial
from cosim.deploy.coordinator.state import ProcInfo
from cosim.deploy.crashes import ProcessCrash
from cosim.net import wire


class Replay(Partial):
    """Plans the crashes and replays the windows to a new life."""

    def _crash_plan(self, w: int) -> None:
        """Once window ``w`` is logged: a crashing process dies now (the others hold its
        batch of its die window), and a new life is asked for at its back window, once
        the dying one is gone."""
        for c in self.crashes:
            info = self.procs.get(c.agent)
            if info is None or not info.alive:
                continue
            if c.die_window == w:
                info.down, info.dying = True, info.life
                self._crash_event(c.agent, "crash", info.life, c.crash_tick * self.dt, w)
            if c.back_window == w + 1:
                info.down = False  # its new life's batch is part of window w + 1
                if info.dying is not None:
                    info.restart_due = True  # asked for when its token goes
                else:
                    self._ask_new_life(c, info, w + 1)

    def _ask_new_life(self, c: ProcessCrash, info: ProcInfo, window: int) -> None:
        """Start a new life of ``info``'s process (or say which command to run), to run live from ``window``."""
        info.life += 1
        info.restart_due = False
        info.restarting, info.ready, info.instance, info.batch_ch = True, False, None, None
        info.status_beat = -1  # the new life counts its statuses from 0
        info.deadline = time.monotonic() + self.startup_timeout_s
        info.replay_sent = 0.0
        self._crash_event(c.agent, "restart", info.life,
                          c.restart_tick * self.dt if c.restart_tick is not None else None, window)
        argv = (f"cosim agent --run-id {self.keys.run_id} --agents {c.agent} --life {info.life}"
                + (f" --secret-file {self.secret_file}" if self.secret_file else ""))
        if self.spawn is not None:
            self.log(f"coordinator: starting a new process for agent {c.agent} (life {info.life})")
            self.spawn(c.agent, list(info.agents), info.life)
        else:
            self.log(f"coordinator: agent {c.agent} needs a new process now: {argv} (with the zenoh "
                     f"flags of the others), within {self.startup_timeout_s:g} s")

    def _died(self, p: int, life: int, how: str = "its liveliness token went") -> None:
        """The planned death of life ``life`` of process ``p``: ``how`` it was seen (its
        token went, and no token is left on its key; or its silence)."""
        info = self.procs[p]
        info.dying = None
        self._crash_event(p, "died", life)
        self.log(f"coordinator: process {p} (life {life}) died as its crash fault says ({how})")
        if info.restart_due:
            self._ask_new_life(next(c for c in self.crashes if c.agent == p), info, self._w)

    def _new_life(self, p: int, msg: dict[str, Any]) -> None:
        """A new life's hello (send it the start and the log of the windows to replay)
        or ready."""
        life = msg["life"]
        info = self.procs.get(p)
        if info is None or not info.restarting or life != info.life:
            wire.count(self.rejected, "control")
            return
        if msg["type"] == "ready":
            if self._from(msg, p):
                info.ready = True
                info.last_seen = time.monotonic()
            return
        if info.instance is None:
            self._admit(info, msg["instance"])
            info.pid, info.host = msg["pid"], msg["host"]
        if not self._from(msg, p):
            self._reject(p, msg, f"another process took life {life} of process {p}")
            return
        if time.monotonic() - info.replay_sent < 2.0:
            return
        from cosim.deploy import crashes

        info.replay_sent = time.monotonic()
        index = self._log_index[:self._w] if self._log_file is not None else []
        groups = crashes.replay_groups([n for _, n in index])
        self._send({**self._start_msg(), "type": "restart", "proc": info.proc, "life": life,
                    "resume_window": self._w, "replay_chunks": len(groups)})
        replay_ch = self.auth.channel("replay", self.keys.replay(info.proc), msg["instance"])
        pub = self._replay_pubs.get(info.proc)
        if pub is None:
            import zenoh

            pub = self._replay_pubs[info.proc] = self._z.declare_publisher(
                self.keys.replay(info.proc), congestion_control=zenoh.CongestionControl.BLOCK)
        for i, g in enumerate(groups):  # read from disk one chunk at a time
            pub.put(replay_ch.seal(crashes.pack_chunk(i, len(groups), self._logged(index[g.start:g.stop]))))

    def _logged(self, entries: list[tuple[int, int]]) -> list[bytes]:
        """The logged aggregates at ``entries`` (offset, length) of the log file."""
        if self._log_file is None:
            return []
        out = []
        for off, n in entries:
            self._log_file.seek(off)
            out.append(self._log_file.read(n))
        self._log_file.seek(0, 2)
        return out
