"""The processes of a run as the coordinator knows them: one :class:`ProcInfo` per
process that joined (its agents, its admitted instance, where it stands in its lives),
and the questions every phase asks of them."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cosim.net import auth


@dataclass
class ProcInfo:
    proc: int
    agents: list[int]
    pid: int | None = None
    host: str | None = None
    #: the random id of the process that said hello (from its hello): its later messages name it, and
    #: its batches' and replay's tags are bound to it; another process claiming the same agents is rejected
    instance: str | None = None
    batch_ch: auth.Channel | None = None  #: the tags of its batches (bound to its instance)
    last_batch: bytes = b""  #: the last of its batches that passed the tag, as it came
    life: int = 0  #: 0, then +1 each time a new process takes over after a crash
    down: bool = False  #: crashed as planned: not part of the barrier until its new life's back window
    #: the life that is about to kill itself (crash fault): its token's going is expected (a new life may
    #: have been asked for meanwhile)
    dying: int | None = None
    restart_due: bool = False  #: its new life is to be asked for once the dying one is gone
    #: its token went (and none is left) before the coordinator logged the die window of its crash
    #: fault: its planned death, seen early (the coordinator may lag the processes by windows)
    token_went: bool = False
    restarting: bool = False  #: a new life was asked for and has not sent its first batch (or results)
    deadline: float = 0.0  #: time.monotonic() by which a restarting life must have joined
    replay_sent: float = 0.0  #: time.monotonic() of the last replay sent to its new life
    ready: bool = False
    alive: bool = True
    result: tuple[dict[str, Any], dict[str, Any]] | None = None
    status: dict[str, Any] | None = None
    status_beat: int = -1  #: count of its latest status: an older (replayed) one refreshes nothing
    last_seen: float = field(default_factory=time.monotonic)


class Roster:
    """The processes of a run of ``n`` agents, by process id; ``channel(p, instance)``
    gives the channel of the batches of the instance admitted as process ``p``."""

    def __init__(self, n: int, channel: Callable[[int, str], auth.Channel]) -> None:
        self.n = n
        self._channel = channel
        self.procs: dict[int, ProcInfo] = {}
        self.proc_of = np.full(n, -1, dtype=np.int64)  #: agent -> its process (once the run went)

    def get(self, p: int | None) -> ProcInfo | None:
        return self.procs.get(p) if p is not None else None

    def __contains__(self, p: object) -> bool:
        return p in self.procs

    def __getitem__(self, p: int) -> ProcInfo:
        return self.procs[p]

    def __iter__(self) -> Any:
        return iter(list(self.procs.values()))

    def __len__(self) -> int:
        return len(self.procs)

    def add(self, info: ProcInfo, instance: str) -> None:
        """Admit ``info`` as the process its id names, as ``instance``."""
        self.procs[info.proc] = info
        self.admit(info, instance)

    def admit(self, info: ProcInfo, instance: str) -> None:
        """``instance`` is the one that speaks as ``info``'s process (its first, or its new life)."""
        info.instance = instance
        info.batch_ch = self._channel(info.proc, instance)

    def is_from(self, msg: dict[str, Any], p: int) -> bool:
        """Whether ``msg`` (authenticated) names the instance that joined as process ``p``
        (another process claiming the same id, or an earlier life, is not it)."""
        info = self.procs.get(p)
        return info is not None and info.instance is not None and msg["instance"] == info.instance

    def hosted(self) -> list[int]:
        """The agents of the processes that joined."""
        return sorted(a for p in self.procs.values() for a in p.agents)

    def covered(self) -> bool:
        """Whether every agent is hosted by a live process, exactly once."""
        hosted = [a for p in self.procs.values() if p.alive for a in p.agents]
        return sorted(hosted) == list(range(self.n))

    def live(self) -> list[ProcInfo]:
        return [i for i in self.procs.values() if i.alive]

    def barrier(self) -> list[int]:
        """The processes whose batch each window of the log waits for."""
        return sorted(p.proc for p in self.procs.values() if p.alive and not p.down)

    def window_seen(self, logged: int) -> int:
        """The furthest window the processes' statuses (or the log, at ``logged``) have reached."""
        return max([logged, *(int(p.status.get("sync", {}).get("windows", 0)) for p in self.procs.values()
                              if p.status is not None)])

    def assignment(self) -> dict[str, list[int]]:
        """Process -> its agents (as the messages spell it)."""
        return {str(p.proc): p.agents for p in self.procs.values()}

    def instances(self) -> dict[str, str]:
        return {str(p.proc): p.instance for p in self.procs.values() if p.instance}

    def went(self) -> None:
        """The run went: each agent's process is fixed, and every process was heard from now."""
        for p in self.procs.values():
            self.proc_of[np.asarray(p.agents, dtype=np.int64)] = p.proc
        for p in self.procs.values():
            p.last_seen = time.monotonic()

    def results(self) -> list[tuple[dict[str, Any], dict[str, Any]]]:
        """The results taken, by process."""
        return [i.result for i in sorted(self.procs.values(), key=lambda i: i.proc) if i.result is not None]
