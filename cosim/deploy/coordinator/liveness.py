"""Liveness: a process that is silent for ``deploy.timeout_s`` or whose token goes is
lost; a stop (a loss with ``on_agent_loss = "stop"``, or an interrupt) ends the run at
the current window; each process's results are taken once."""

from __future__ import annotations

import time
from typing import Any

from cosim.deploy import protocol as P
from cosim.deploy.coordinator.bus import Bus, Clock
from cosim.deploy.coordinator.plan import Log, Plan
from cosim.deploy.coordinator.replay import Replay
from cosim.deploy.coordinator.roster import Roster
from cosim.deploy.coordinator.windows import Windows
from cosim.deploy.protocol import proc_life_of_key, proc_of_key


class Liveness:
    """Decides, for the processes of ``roster``, who is lost (kept in :attr:`lost`) and
    when the run stops (:attr:`stopped`), and takes their results;
    ``windows`` goes on (or halts) after a loss, ``replay`` hears of a planned death."""

    def __init__(self, plan: Plan, bus: Bus, roster: Roster, windows: Windows, replay: Replay,
                 clock: Clock, say: Log) -> None:
        self.plan = plan
        self.bus = bus
        self.roster = roster
        self.windows = windows
        self.replay = replay
        self.clock = clock
        self.say = say
        self.lost: list[dict[str, Any]] = []
        self.reset()

    def reset(self) -> None:
        """Back to before the first window."""
        self._stopped: tuple[int, str] | None = None  # (window, why) once the run is stopping
        self._changed = True  # a loss or a result: look again at who is still owed

    @property
    def stopped(self) -> tuple[int, str] | None:
        """(the window the run stops at, why) once it is stopping; None while it goes on."""
        return self._stopped

    def check_silence(self) -> None:
        """A live process that has sent nothing for ``timeout_s`` (a running process sends a
        status every ``deploy.status_interval_s`` of simulated time, and a heartbeat
        every 0.5 s while it waits for the others) is lost; a life about to die (crash
        fault) silent that long has died."""
        now = time.monotonic()
        timeout = self.plan.timeout_s
        procs = list(self.roster)
        if any(i.restarting and i.alive for i in procs):
            self.bus.send({"type": "hold"})  # the others: wait on, a new life is joining
        for info in procs:
            if info.restarting and info.alive and info.result is None:
                if now > info.deadline:
                    self.lose(info.proc, f"its new life (after a crash) did not join within "
                                         f"{self.plan.startup_timeout_s:g} s (deploy.startup_timeout_s)")
                continue
            if info.dying is not None and now - info.last_seen > timeout:
                # its token's going was not seen (someone else's token on its key hid it): its silence
                self.replay.died(info.proc, info.dying, f"silent for {timeout:g} s (deploy.timeout_s)")
                continue  # its new life (if asked for now) has its own bound
            if info.down:
                continue
            if info.alive and info.result is None and now - info.last_seen > timeout:
                owed = "results" if self._stopped is not None else "status"
                self.lose(info.proc, f"no {owed} within {timeout:g} s (deploy.timeout_s)")

    def liveliness(self, key: str, payload: bytes) -> None:
        """A liveliness token appearing (``+``) or going (``-``) while the run goes on. Its
        going is a hint only (anyone may undeclare a token of their own on that key): a
        process is lost, or a dying life (crash fault) has died, only once no token is
        left on its key (:func:`cosim.deploy.protocol.token_gone`); a token of a life
        not admitted yet proves nothing (a new life declares its token before its hello)."""
        p, life = proc_life_of_key(key)
        if p is None:
            self.bus.count("proc")  # not a token of a process as the keys spell it
            return
        info = self.roster.get(p)
        if payload != b"-" or info is None:
            return
        if info.dying is not None and life == info.dying:  # the planned death of a crashing agent's process
            if self.bus.token_gone(key):
                self.replay.died(p, life)
        elif life == info.life and info.instance is not None and info.alive and info.result is None \
                and not info.down:
            if not self.bus.token_gone(key):
                return
            if self._crash_ahead(p, life):  # it dies at its die window, which the log has not reached
                info.token_went = True  # its death once that window is logged (or its silence: lost)
            else:
                self.lose(p, "its liveliness token was dropped and none is left on its key (process died or "
                             "lost its session)")

    def _crash_ahead(self, p: int, life: int) -> bool:
        """Whether life ``life`` of process ``p`` has a planned crash whose die window is not
        logged yet (life 0: a new life runs to the end)."""
        return life == 0 and any(c.agent == p and c.die_window >= self.windows.window for c in self.plan.crashes)

    def lose(self, p: int, why: str) -> None:
        """Process ``p`` is lost, ``why``: every process is told; the run stops or goes on without it."""
        info = self.roster[p]
        info.alive = False
        info.restarting = False
        self._changed = True
        tick = self.windows.progress_tick()
        dt = self.plan.dt
        self.lost.append({"proc": p, "agents": info.agents, "tick": tick, "sim_time_s": tick * dt,
                          "wall_time_s": self.clock.since_go(), "reason": why})
        self.say(f"coordinator: lost process {p} (agents {info.agents}) at t = {tick * dt:.3f} s: {why}")
        self.bus.send({"type": "lost", "proc": p, "reason": why})  # the others wait for it no more
        if self.plan.on_loss == "stop":
            self.stop(f"process {p} lost: {why}")
        else:
            self.windows.advance()

    def stop(self, why: str) -> None:
        """Stop the run (once): the processes agree on the window through their batches
        (each one flags its next batch), each live process reports at that window's
        boundary, and has ``deploy.timeout_s`` from now to do so. A process that is
        down or restarting (a crash fault) cannot: it is lost at once."""
        if self._stopped is not None:
            return
        n_windows = self.plan.n_windows
        self._stopped = (n_windows, why)
        self.windows.halt()
        self.bus.send({"type": "stop", "window": n_windows, "reason": why})
        now = time.monotonic()
        for info in list(self.roster):
            info.last_seen = max(info.last_seen, now)
            if info.alive and info.result is None and (info.down or info.restarting):
                self.lose(info.proc, "the run stopped while its agent was down (crash fault)")
        self._changed = True

    def result(self, key: str, payload: bytes) -> None:
        """A process's results: taken once, from the instance admitted as it, and acknowledged."""
        p = proc_of_key(key)
        count = self.bus.count
        if p is None or p >= self.plan.n:
            count("proc")
            return
        got = self.bus.open_result(p, key, payload)
        if got is None:
            return
        meta, arrays = got
        if meta["proc"] != p or p not in self.roster:
            count("proc")
            return
        if not self.roster.is_from(meta, p):
            count("result")
            return
        info = self.roster[p]
        if info.result is None and info.alive:
            info.restarting = False
            info.result = (meta, arrays)
            info.last_seen = time.monotonic()
            self._changed = True
            self._bound_stop(meta)
        self.bus.send({"type": "ack", "proc": p})

    def _bound_stop(self, meta: dict[str, Any]) -> None:
        """A process stopped at the boundary of window ``w``: every other one can at the
        latest stop there too (one that saw no flag, its batch of the stop window having
        come from a process lost since, would otherwise wait on)."""
        if self._stopped is None or meta["complete"] or meta["end_tick"] <= 0:
            return
        w = self.plan.schedule.index(int(meta["end_tick"]) - 1)
        if w < self._stopped[0]:
            self._stopped = (w, self._stopped[1])
            self.bus.send({"type": "stop", "window": w, "reason": self._stopped[1]})

    def done(self) -> bool:
        """Whether every live process has reported, looked at again after a loss or a
        result only (DeployError if none is live)."""
        if not self._changed:
            return False
        self._changed = False
        return self.all_reported()

    def all_reported(self) -> bool:
        """Whether every live process has reported (DeployError if none is live)."""
        live = self.roster.live()
        if not live:
            raise P.DeployError("coordinator: every agent process is gone"
                                + "".join(f"; {x['proc']}: {x['reason']}" for x in self.lost))
        return all(i.result is not None for i in live)
