"""Liveness: a process that is silent for ``deploy.timeout_s`` or whose token goes is
lost; a stop (a loss with ``on_agent_loss = "stop"``, or an interrupt) ends the run at
the current window; each process's results are taken once."""

from __future__ import annotations

import time
from typing import Any

from cosim.deploy import protocol as P
from cosim.deploy.coordinator.windows import Windows
from cosim.deploy.protocol import proc_life_of_key, proc_of_key
from cosim.net import wire


class Liveness(Windows):
    """Loses silent processes, stops the run, takes the results."""

    def _check_silence(self) -> None:
        """A live process that has sent nothing for ``timeout_s`` (a running process sends a
        status every ``deploy.status_interval_s`` of simulated time, and a heartbeat
        every 0.5 s while it waits for the others) is lost; a life about to die (crash
        fault) silent that long has died."""
        now = time.monotonic()
        if any(i.restarting and i.alive for i in self.procs.values()):
            self._send({"type": "hold"})  # the others: wait on, a new life is joining
        for info in list(self.procs.values()):
            if info.restarting and info.alive and info.result is None:
                if now > info.deadline:
                    self._lose(info.proc, f"its new life (after a crash) did not join within "
                                          f"{self.startup_timeout_s:g} s (deploy.startup_timeout_s)")
                continue
            if info.dying is not None and now - info.last_seen > self.timeout_s:
                # its token's going was not seen (someone else's token on its key hid it): its silence
                self._died(info.proc, info.dying, f"silent for {self.timeout_s:g} s (deploy.timeout_s)")
                continue  # its new life (if asked for now) has its own bound
            if info.down:
                continue
            if info.alive and info.result is None and now - info.last_seen > self.timeout_s:
                owed = "results" if self._stopped is not None else "status"
                self._lose(info.proc, f"no {owed} within {self.timeout_s:g} s (deploy.timeout_s)")

    def _liveliness(self, key: str, payload: bytes) -> None:
        """A liveliness token appearing (``+``) or going (``-``) while the run goes on. Its
        going is a hint only (anyone may undeclare a token of their own on that key): a
        process is lost, or a dying life (crash fault) has died, only once no token is
        left on its key (:func:`cosim.deploy.protocol.token_gone`); a token of a life
        not admitted yet proves nothing (a new life declares its token before its hello)."""
        p, life = proc_life_of_key(key)
        if p is None:
            wire.count(self.rejected, "proc")  # not a token of a process as the keys spell it
            return
        info = self.procs.get(p)
        if payload != b"-" or info is None:
            return
        if info.dying is not None and life == info.dying:  # the planned death of a crashing agent's process
            if P.token_gone(self._z, key, self.rejected):
                self._died(p, life)
        elif life == info.life and info.instance is not None and info.alive and info.result is None \
                and not info.down:
            if P.token_gone(self._z, key, self.rejected):
                self._lose(p, "its liveliness token was dropped and none is left on its key (process died or "
                              "lost its session)")

    def _lose(self, p: int, why: str) -> None:
        info = self.procs[p]
        info.alive = False
        info.restarting = False
        self._changed = True
        tick = self._progress_tick()
        wall = time.perf_counter() - self._go_wall if self._go_wall is not None else 0.0
        self.lost.append({"proc": p, "agents": info.agents, "tick": tick, "sim_time_s": tick * self.dt,
                          "wall_time_s": wall, "reason": why})
        self.log(f"coordinator: lost process {p} (agents {info.agents}) at t = {tick * self.dt:.3f} s: {why}")
        self._send({"type": "lost", "proc": p, "reason": why})  # the others wait for it no more
        if self.on_loss == "stop":
            self._stop(f"process {p} lost: {why}")
        else:
            self._advance()

    def _stop(self, why: str) -> None:
        """Stop the run (once): the processes agree on the window through their batches
        (each one flags its next batch), each live process reports at that window's
        boundary, and has ``deploy.timeout_s`` from now to do so. A process that is
        down or restarting (a crash fault) cannot: it is lost at once."""
        if self._stopped is not None:
            return
        self._stopped = (self.n_windows, why)
        self._send({"type": "stop", "window": self.n_windows, "reason": why})
        now = time.monotonic()
        for info in list(self.procs.values()):
            info.last_seen = max(info.last_seen, now)
            if info.alive and info.result is None and (info.down or info.restarting):
                self._lose(info.proc, "the run stopped while its agent was down (crash fault)")
        self._changed = True

    def _result(self, key: str, payload: bytes) -> None:
        p = proc_of_key(key)
        if p is None or p >= self.n:
            wire.count(self.rejected, "proc")
            return
        got = P.unpack_result(self._result_ch[p], payload, self.rejected, came_on=key)
        if got is None:
            return
        meta, arrays = got
        if meta["proc"] != p or p not in self.procs:
            wire.count(self.rejected, "proc")
            return
        if not self._from(meta, p):
            wire.count(self.rejected, "result")
            return
        info = self.procs[p]
        if info.result is None and info.alive:
            info.restarting = False
            info.result = (meta, arrays)
            info.last_seen = time.monotonic()
            self._changed = True
            self._bound_stop(meta)
        self._send({"type": "ack", "proc": p})

    def _bound_stop(self, meta: dict[str, Any]) -> None:
        """A process stopped at the boundary of window ``w``: every other one can at the
        latest stop there too (one that saw no flag, its batch of the stop window having
        come from a process lost since, would otherwise wait on)."""
        if self._stopped is None or meta["complete"] or meta["end_tick"] <= 0:
            return
        w = self.schedule.index(int(meta["end_tick"]) - 1)
        if w < self._stopped[0]:
            self._stopped = (w, self._stopped[1])
            self._send({"type": "stop", "window": w, "reason": self._stopped[1]})
