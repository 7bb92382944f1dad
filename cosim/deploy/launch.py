"""``cosim deploy``: a coordinator in this process and P agent processes on this machine.

The coordinator's session (a zenoh router) listens on ``tcp/127.0.0.1:<free
port>`` (or as the zenoh flags say); each agent process runs what ``cosim agent
--agents ...`` runs, as a zenoh peer connecting to it (and, through its gossip, to
every other agent process), in a process group of its own (a Ctrl-C at the terminal
reaches the coordinator only, which stops the run and gathers), with its output in
``<out>/deploy/proc-<p>.log``. The agent processes are forked from a zygote that has
loaded the compiled kernels once (:mod:`cosim.deploy.zygote`): that is most of an
agent process's start-up.

The run's secret (:mod:`cosim.net.auth`) is made here and handed to the zygote
through its stdin, a pipe: never on a command line (which every user of the machine
can read) nor in the environment (which stays readable in ``/proc/<pid>/environ``
for the process's life and is inherited by whatever it starts); the agent processes
inherit it in memory.
"""

from __future__ import annotations

import signal
import subprocess
import time
from collections.abc import Collection, Sequence
from pathlib import Path
from typing import IO, Any, Protocol

from cosim import config
from cosim.config.runspec import RunSpec
from cosim.deploy import placement
from cosim.deploy import protocol as P
from cosim.deploy.coordinator import Coordinator, Log, Progress, default_run_id
from cosim.deploy.zygote import Child, Zygote
from cosim.net import zsession
from cosim.sim.kernel import Result
from radios.kernels import CompileProgress

Cfg = dict[str, dict[str, Any]]
TERM_GRACE_S = 2.0  #: how long :meth:`Deployment.close` lets its agent processes end on SIGTERM, s


#: where each local agent process listens: loopback, a port of the system's choosing
AGENT_LISTEN = "tcp/127.0.0.1:0"


def agents_spec(spec: zsession.SessionSpec) -> zsession.SessionSpec:
    """How local agent processes reach a coordinator whose session is ``spec``: as zenoh
    peers connecting to the endpoints it listens on (a wildcard address as loopback),
    else to the router it connects to, each listening on :data:`AGENT_LISTEN`; the
    router's gossip tells them of each other, and each connects to every other one,
    so that their batches go straight from one to another (one hop, no router)."""
    ends = tuple(_reachable(e) for e in spec.listen) or spec.connect
    if not ends:
        raise P.DeployError("the coordinator neither listens (--listen) nor connects (--connect) anywhere: "
                            "its agent processes could not reach it")
    return zsession.SessionSpec(mode="peer", connect=ends, listen=(AGENT_LISTEN,))


def _reachable(endpoint: str) -> str:
    """A listen endpoint as a local client connects to it: ``0.0.0.0`` and ``[::]`` as loopback."""
    proto, sep, rest = endpoint.partition("/")
    addr = rest.split("#", 1)[0].split("?", 1)[0]
    host, _, port = addr.rpartition(":")
    if not sep or not host or not port.isdigit() or int(port) == 0:
        raise P.DeployError(f"--listen {endpoint!r}: the agent processes need an endpoint with a host and a "
                            f"port, e.g. {zsession.loopback(zsession.DEFAULT_PORT)}")
    local = {"0.0.0.0": "127.0.0.1", "[::]": "[::1]"}.get(host, host)
    return f"{proto}/{local}:{port}"


class Deployment:
    """A coordinator and its local agent processes (use as a context manager)."""

    def __init__(self, cfg: RunSpec | Cfg, processes: int, *, log_dir: str | Path, run_id: str | None = None,
                 realtime: float | None = None, lookahead_ms: float | None = None,
                 progress: Progress | None = None, log: Log | None = None,
                 port: int | None = None, out: str | Path | None = None,
                 spec: zsession.SessionSpec | None = None, secret: bytes | None = None,
                 priority: int | None = None) -> None:

        self.run_id = run_id or default_run_id()
        run = config.spec(cfg)
        self.n = run.team.n
        self.assignment = placement.of_config(run, processes)
        if spec is None:  # a router on loopback
            spec = zsession.SessionSpec(mode="router", listen=(zsession.loopback(port or zsession.free_port()),))
        self.spec = spec  #: the coordinator's session
        self.agent_spec = agents_spec(spec)
        self.coordinator = Coordinator(
            run, self.run_id, spec,
            realtime=realtime, lookahead_ms=lookahead_ms, progress=progress, out=out, secret=secret,
            **({"log": log} if log is not None else {}))
        self.secret = self.coordinator.secret  #: the run's (a fresh one unless given)
        self.log_dir = Path(log_dir)
        self.children: dict[int, Child | subprocess.Popen[bytes]] = {}
        self.former: dict[int, list[Child | subprocess.Popen[bytes]]] = {}  #: earlier lives (crashed), by process
        self.coordinator.spawn = self._spawn
        self.cfg = run.table  #: the resolved table, for the processes (as TOML)
        self.priority = priority  #: the agent processes' SCHED_FIFO priority (--realtime-priority), or None
        self.zygote: Zygote | None = None
        self.on_compile: CompileProgress | None = None  #: told of each kernel the zygote compiles
        self._logs: list[IO[bytes]] = []

    @property
    def endpoint(self) -> str:
        """Where the agent processes connect (the first of them)."""
        return self.agent_spec.connect[0]

    def start(self) -> None:
        """Open the coordinator's session, then start the agent processes: forked from a
        warm zygote (:mod:`cosim.deploy.zygote`, which loads the kernels once for all)."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.zygote = Zygote(self.secret, self.cfg, self.log_dir / "zygote.log", self.on_compile)
        self.coordinator.open()
        self.zygote.wait_ready(self.coordinator.startup_timeout_s)
        for agents in self.assignment:
            self._start_agent(agents, 0)

    def _start_agent(self, agents: Sequence[int], life: int) -> None:
        if self.zygote is None:  # pragma: no cover - started in start()
            raise P.DeployError("the deployment is not started")
        name = f"proc-{agents[0]}" + (f".{life}" if life else "")
        self.children[agents[0]] = self.zygote.fork(list(agents), self.run_id, self.agent_spec,
                                                    self.coordinator.startup_timeout_s, life,
                                                    self.log_dir / f"{name}.log", self.priority)

    def _spawn(self, proc: int, agents: list[int], life: int) -> None:
        """The coordinator's request for a new life of process ``proc`` (its agent crashed)."""
        old = self.children.pop(proc, None)
        if old is not None:
            self.former.setdefault(proc, []).append(old)
        self._start_agent(agents, life)

    def run(self) -> Result:
        """Run to the end and gather; the agent processes are then waited for."""
        try:
            res = self.coordinator.run()
        except P.DeployError as e:
            raise P.DeployError(f"{e}{self._tails()}") from None
        res.summary["deploy"]["logs"] = str(self.log_dir)
        if self.zygote is not None:  # the agent processes' kernels, loaded or compiled before the clock
            res.summary["compile_s"] = self.zygote.compile_s
        lost = {int(x["proc"]) for x in self.coordinator.lost}
        res.summary["deploy"]["exit_codes"] = self.wait(timeout=self.coordinator.timeout_s, lost=lost)
        res.summary["deploy"]["former_exit_codes"] = {  # of the lives that crashed (-9: SIGKILL)
            str(p): [_wait_code(c) for c in olds] for p, olds in self.former.items()}
        return res

    def wait(self, timeout: float, lost: Collection[int] = ()) -> dict[str, int | None]:
        """Exit codes of the agent processes, all waited for together for at most
        ``timeout`` s (None: still running then, and killed). The processes in
        ``lost`` (the coordinator gave up on them) are killed at once if still there:
        one that is stopped or hung would answer nothing else (-9)."""
        for p in lost:
            child = self.children.get(p)
            if child is not None and child.poll() is None:
                child.kill()
        deadline = time.monotonic() + timeout
        codes: dict[str, int | None] = {}
        for p, child in self.children.items():
            try:
                codes[str(p)] = child.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()
                codes[str(p)] = None
        return codes

    def _tails(self) -> str:
        out = []
        for p, child in self.children.items():
            code = child.poll()
            if code not in (None, 0):
                path = self.log_dir / f"proc-{p}.log"
                tail = path.read_text(errors="replace").strip().splitlines()[-5:] if path.exists() else []
                out.append(f"\n  process {p} exited with {code}: " + " | ".join(tail))
        return "".join(out)

    def close(self) -> None:
        """Stop whatever is still running (by process id) and close the session: SIGTERM
        and SIGCONT (a stopped process acts on a signal only once continued), then
        SIGKILL for those still there after :data:`TERM_GRACE_S` in all."""
        stop_processes([*self.children.values(), *(c for olds in self.former.values() for c in olds)],
                       TERM_GRACE_S)
        for f in self._logs:
            f.close()
        if self.zygote is not None:
            self.zygote.close()
        self.coordinator.close()

    def __enter__(self) -> Deployment:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _wait_code(child: Child | subprocess.Popen[bytes]) -> int | None:
    try:
        return child.wait(timeout=10)
    except subprocess.TimeoutExpired:
        return None


def deploy(cfg: RunSpec | Cfg, processes: int, *, log_dir: str | Path, **kw: Any) -> Result:
    """Run ``cfg`` on ``processes`` local agent processes; the merged result."""
    with Deployment(cfg, processes, log_dir=log_dir, **kw) as d:
        return d.run()


class Stoppable(Protocol):
    """What :func:`stop_processes` uses of a child process (:class:`subprocess.Popen`,
    or a forked one, :class:`cosim.deploy.zygote.Child`)."""

    def poll(self) -> int | None: ...
    def wait(self, timeout: float | None = None) -> int: ...
    def send_signal(self, sig: int) -> None: ...
    def terminate(self) -> None: ...
    def kill(self) -> None: ...


def stop_processes(procs: Sequence[Stoppable], grace_s: float) -> None:
    """SIGTERM and SIGCONT to what still runs (a stopped process acts on a signal only once
    continued), SIGKILL to what is left after ``grace_s`` (s) in all; every one reaped."""
    for child in procs:
        if child.poll() is None:
            child.terminate()
            child.send_signal(signal.SIGCONT)
    deadline = time.monotonic() + grace_s
    for child in procs:
        try:
            child.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
