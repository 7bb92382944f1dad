"""A deployment across network stacks: machines as Linux network namespaces (root; prints figures).

The topology of ``netns.sh`` (next to this file): K machines ``PREFIX-m1 .. PREFIX-mK``
(198.18.0.1 .. K) and the coordinator's ``PREFIX-c`` (198.18.0.100), each with its own
network stack, joined by veth pairs to a bridge in ``PREFIX-sw``. As on real machines:

* the coordinator (``cosim coordinator``, a zenoh router) listens on
  ``tcp/198.18.0.100:7447`` in its namespace;
* every machine runs one zenoh router (``zrouter.py``; ``zenohd`` would do the same)
  listening on ``tcp/127.0.0.1:7447`` for its own agent processes and
  connected to the coordinator's endpoint;
* every machine runs its agent processes (``cosim agent --connect tcp/127.0.0.1:7447``),
  clients of their machine's router; so a window's aggregate crosses each machine's link
  once, whatever the number of processes there.

Every piece is started through the command line only (``ip netns exec NS python -m
cosim ...``), with the run's secret in a file of mode 600 that every piece is given
with ``--secret-file`` (the namespaces share the file system; on real machines copy it
by scp). Readiness is by signals: a router's ``zrouter: ready`` line (it is connected
to the coordinator then), the coordinator's exit and its ``summary.json``.

The experiment: the in-process run (``cosim run``, same ``--set`` values and seed), then
the deployment without and with a bandwidth limit (``tc tbf`` on both ends of every
link), each checked bit for bit against it; then, as anchors in the same run,
``cosim deploy`` of as many processes on loopback and the plain zenoh barrier of as
many processes (``experiments/bench/bench_barrier.py``, router layout).

    python experiments/deploy/netns_deploy.py                          # 0.5 s, 3 x 2 processes, 2mbit
    python experiments/deploy/netns_deploy.py --duration 2 --rate 1mbit --json netns.json
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, cast

import numpy as np

from cosim.deploy.launch import stop_processes

HERE = Path(__file__).resolve().parent
NETNS = HERE / "netns.sh"
ZROUTER = HERE / "zrouter.py"
SUBNET = "198.18.0"  #: RFC 2544's benchmarking range, as in netns.sh
COORDINATOR_ADDR = f"{SUBNET}.100"
PORT = 7447  #: every router's port (zenoh's usual one): each namespace has its own
COSIM = [sys.executable, "-m", "cosim"]
STOP_GRACE_S = 5.0  #: how long the pieces get to end on SIGTERM before SIGKILL, s


# -- the namespaces ----------------------------------------------------------------------
def _netns(*args: str) -> str:
    """``netns.sh ARGS``; its stdout. ``RuntimeError`` with its stderr if it fails."""
    p = subprocess.run(["bash", str(NETNS), *args], capture_output=True, text=True, timeout=120, check=False)
    if p.returncode != 0:
        raise RuntimeError(f"netns.sh {' '.join(args)}: {p.stderr.strip() or f'exit {p.returncode}'}")
    return p.stdout


def unavailable(*, limit: bool = False) -> str | None:
    """Why the namespaces cannot be made here (None: they can); with ``limit``, also
    the token-bucket limit on their links. It makes a probe topology and deletes it."""
    if sys.platform != "linux":
        return "network namespaces are Linux only"
    if os.geteuid() != 0:
        return "making network namespaces needs root"
    for tool in ("ip", "tc", "bash"):
        if shutil.which(tool) is None:
            return f"no {tool} command (iproute2)"
    try:
        with namespaces(machines=1) as topo:
            if limit:
                topo.limit("1mbit")
    except (RuntimeError, OSError, subprocess.TimeoutExpired) as e:
        return f"cannot make the namespaces, veth pairs and bridge{' and tbf limits' if limit else ''}: {e}"
    return None


class LinkStats(NamedTuple):
    """Counters of one interface: what it sent and received, and its qdisc's."""

    tx_bytes: int
    rx_bytes: int
    qdisc_bytes: int  #: sent through a tbf limit (0 without one)
    overlimits: int  #: times a packet had to wait for tokens (the limit was binding)
    drops: int  #: packets the tbf queue dropped (TCP sends them again)

    def since(self, before: LinkStats) -> LinkStats:
        """The counts between ``before`` and these (a qdisc replaced in between restarts its own)."""
        return LinkStats(*(a - b if a >= b else a for a, b in zip(self, before, strict=True)))


@dataclass(frozen=True)
class Topology:
    """Namespaces made by ``netns.sh up PREFIX MACHINES`` (see :func:`namespaces`)."""

    prefix: str
    machines: int = 3

    def ns(self, host: str) -> str:
        """The namespace of ``c`` (the coordinator), ``m1`` .. ``mK`` or ``sw``."""
        return f"{self.prefix}-{host}"

    @property
    def hosts(self) -> list[str]:
        """The machines' hosts, ``m1`` .. ``mK``."""
        return [f"m{k}" for k in range(1, self.machines + 1)]

    @property
    def coordinator_endpoint(self) -> str:
        return f"tcp/{COORDINATOR_ADDR}:{PORT}"

    def exec(self, host: str, argv: Sequence[str]) -> list[str]:
        """``argv`` run in the namespace of ``host``."""
        return ["ip", "netns", "exec", self.ns(host), *argv]

    def limit(self, rate: str) -> None:
        """A tbf limit of ``rate`` (tc units: ``2mbit``) on both ends of every link."""
        _netns("limit", self.prefix, rate)

    def unlimit(self) -> None:
        _netns("unlimit", self.prefix)

    def stats(self, host: str) -> LinkStats:
        """The counters of ``host``'s eth0 (its link to the switch) and of its qdisc."""
        def ip_json(*args: str) -> Any:
            out = subprocess.run(["ip", *args], capture_output=True, text=True, check=True, timeout=30).stdout
            return json.loads(out)

        link = ip_json("-n", self.ns(host), "-s", "-j", "link", "show", "dev", "eth0")[0]["stats64"]
        qd = json.loads(subprocess.run(["tc", "-n", self.ns(host), "-s", "-j", "qdisc", "show", "dev", "eth0"],
                                       capture_output=True, text=True, check=True, timeout=30).stdout)
        tbf = [q for q in qd if q.get("kind") == "tbf"]
        t = tbf[0] if tbf else {}
        return LinkStats(link["tx"]["bytes"], link["rx"]["bytes"], int(t.get("bytes", 0)),
                         int(t.get("overlimits", 0)), int(t.get("drops", 0)))


@contextmanager
def namespaces(prefix: str | None = None, machines: int = 3) -> Iterator[Topology]:
    """Make the namespaces (``prefix``: default a fresh ``cz`` + 8 hex digits), yield
    them, and delete them (what runs in them killed) however the block ends."""
    topo = Topology(prefix or f"cz{secrets.token_hex(4)}", machines)
    try:
        _netns("up", topo.prefix, str(machines))
        yield topo
    finally:
        _netns("down", topo.prefix)


# -- one deployment across them ------------------------------------------------------------
def split(n_agents: int, machines: int, per_machine: int) -> list[list[str]]:
    """Contiguous blocks of agent ids (``--agents`` values), ``per_machine`` processes
    on each machine: ``[["0-1", "2-3"], ["4-5", "6-7"], ["8", "9"]]`` for 10, 3, 2."""
    blocks = np.array_split(np.arange(n_agents), machines * per_machine)
    if any(b.size == 0 for b in blocks):
        raise ValueError(f"{n_agents} agents cannot fill {machines * per_machine} processes")
    ids = [f"{b[0]}-{b[-1]}" if b.size > 1 else f"{b[0]}" for b in blocks]
    return [ids[k * per_machine:(k + 1) * per_machine] for k in range(machines)]


def write_secret(path: Path) -> Path:
    """A fresh run secret (64 hex digits) in a new file of mode 600, as the README makes one."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(secrets.token_hex(32) + "\n")
    return path


@dataclass
class Deployment:
    """A deployment's outcome."""

    out: Path  #: the coordinator's output folder
    code: int  #: the coordinator's exit code
    agent_codes: dict[str, int | None]  #: each agent process's (by ``--agents``)
    elapsed_s: float  #: from starting the coordinator to its exit (start-up included), s
    logs: Path
    link: LinkStats  #: the counters of the coordinator's link during the deployment
    summary: dict[str, Any] = field(default_factory=dict)

    def log_tail(self) -> str:
        """The last lines of every log, for a failure's message."""
        return log_tails(self.logs)


def log_tails(logs: Path, lines: int = 15) -> str:
    """The last ``lines`` of every log in ``logs``."""
    return "\n".join(f"--- {p.name}\n" + "\n".join(p.read_text(errors="replace").splitlines()[-lines:])
                     for p in sorted(logs.glob("*.log")))


def _set_flags(sets: Sequence[str]) -> list[str]:
    return [a for s in sets for a in ("--set", s)]


def _start(argv: list[str], log: Path) -> subprocess.Popen[bytes]:
    with log.open("wb") as f:
        return subprocess.Popen(argv, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)


def _wait_line(log: Path, text: str, watched: Sequence[subprocess.Popen[bytes]], deadline: float) -> None:
    """Until a line of ``log`` holds ``text``; ``RuntimeError`` if a watched process ends first."""
    while time.monotonic() < deadline:
        if any(text in line for line in log.read_text(errors="replace").splitlines()):
            return
        for p in watched:
            if p.poll() is not None:
                what = " ".join(cast(list[str], p.args)[3:7])  # after ip netns exec NS
                raise RuntimeError(f"{what} ... ended with {p.returncode} before {log.name} "
                                   f"said {text!r}\n{log_tails(log.parent)}")
        time.sleep(0.05)  # polling a file against a deadline
    raise RuntimeError(f"{log.name} did not say {text!r} in time\n{log_tails(log.parent)}")


def run_deployment(topo: Topology, work: Path, *, sets: Sequence[str], seed: int, per_machine: int = 2,
                   n_agents: int = 10, timeout_s: float = 300.0) -> Deployment:
    """One deployment across ``topo``: the coordinator in ``c``, on every machine a router
    (``zrouter.py``) and ``per_machine`` agent processes; outputs, logs and the secret in
    ``work``. Every process it starts is gone when it returns; ``RuntimeError`` if one
    does not come up or the run is not over within ``timeout_s`` (s)."""
    work.mkdir(parents=True, exist_ok=True)
    logs = work / "logs"
    logs.mkdir(exist_ok=True)
    secret = ["--secret-file", str(write_secret(work / "secret"))]
    run_id = f"netns-{secrets.token_hex(4)}"
    deadline = time.monotonic() + timeout_s
    startup = f"{min(timeout_s, 120.0):g}"
    router = [sys.executable, str(ZROUTER), "--connect-timeout", startup]
    procs: list[subprocess.Popen[bytes]] = []
    agents: dict[str, subprocess.Popen[bytes]] = {}
    before = topo.stats("c")
    t0 = time.monotonic()
    try:
        coord = _start(topo.exec("c", [
            *COSIM, "coordinator", "--run-id", run_id, "--out", str(work / "out"), "--seed", str(seed),
            *_set_flags(sets), "--set", f"deploy.startup_timeout_s={startup}", "--quiet", "--no-figures",
            "--mode", "router", "--listen", topo.coordinator_endpoint, *secret]), logs / "coordinator.log")
        procs.append(coord)
        for host in topo.hosts:  # each machine's router, connected to the coordinator's endpoint
            log = logs / f"router-{host}.log"
            r = _start(topo.exec(host, [*router, "--listen", f"tcp/127.0.0.1:{PORT}",
                                        "--connect", topo.coordinator_endpoint]), log)
            procs.append(r)
            _wait_line(log, "ready", [r, coord], deadline)
        for host, ids in zip(topo.hosts, split(n_agents, topo.machines, per_machine), strict=True):
            for a in ids:
                agents[a] = _start(topo.exec(host, [
                    *COSIM, "agent", "--run-id", run_id, "--agents", a, "--startup-timeout", startup,
                    "--connect", f"tcp/127.0.0.1:{PORT}", *secret]), logs / f"agent-{host}-{a}.log")
                procs.append(agents[a])
        try:
            code = coord.wait(timeout=max(1.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"the deployment was not over within {timeout_s:g} s\n{log_tails(logs)}") from None
        elapsed = time.monotonic() - t0
        for p in agents.values():  # they leave once their results are acknowledged
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                pass
    finally:
        stop_processes(procs, STOP_GRACE_S)
    dep = Deployment(work / "out", code, {a: p.returncode for a, p in agents.items()}, elapsed, logs,
                     topo.stats("c").since(before))
    path = dep.out / "summary.json"
    if path.exists():
        dep.summary = json.loads(path.read_text())
    return dep


# -- against the in-process run --------------------------------------------------------------
def _cosim(argv: Sequence[str]) -> None:
    """``python -m cosim ARGV``; ``RuntimeError`` with its stderr if it fails."""
    p = subprocess.run([*COSIM, *argv], capture_output=True, text=True, timeout=600, check=False)
    if p.returncode != 0:
        raise RuntimeError(f"cosim {' '.join(argv)}: exit {p.returncode}: {p.stderr.strip()[-2000:]}")


def run_inproc(out: Path, *, sets: Sequence[str], seed: int) -> Path:
    """``cosim run`` with the same ``--set`` values and seed, into ``out``."""
    _cosim(["run", "--seed", str(seed), *_set_flags(sets), "--out", str(out), "--quiet", "--no-figures"])
    return out


class _Folder(NamedTuple):
    summary: dict[str, Any]
    timeseries: dict[str, np.ndarray]


def _load(folder: Path) -> _Folder:
    with np.load(folder / "timeseries.npz") as z:
        ts = {k: z[k] for k in z.files}
    return _Folder(json.loads((folder / "summary.json").read_text()), ts)


def differences(a: Path, b: Path) -> str | None:
    """How two run folders differ (None: bit-identical), as ``cosim.testing.compare``
    says: every ``summary.json`` figure but the wall-clock ones, every
    ``timeseries.npz`` array."""
    from cosim import testing

    cmp = testing.compare(_load(a), _load(b))  # type: ignore[arg-type]
    return None if cmp.identical else str(cmp)


# -- the experiment -----------------------------------------------------------------------
def _loopback_deploy(out: Path, *, sets: Sequence[str], seed: int, processes: int) -> dict[str, Any]:
    """``cosim deploy -P processes`` on loopback (one machine): its ``summary.json``."""
    _cosim(["deploy", "-P", str(processes), "--seed", str(seed), *_set_flags(sets), "--out", str(out),
            "--quiet", "--no-figures"])
    return dict(json.loads((out / "summary.json").read_text()))


def _barrier(n: int) -> Any:
    """The plain zenoh barrier of ``n`` processes on loopback (router layout)."""
    sys.path.insert(0, str(HERE.parent / "bench"))
    import bench_barrier

    return bench_barrier.barrier(n, 2000, mode="router")


def _row(what: str, dep: Deployment, same: str | None) -> dict[str, Any]:
    s = dep.summary
    c = dep.link
    print(f"{what:<14} wall {s['wall_time_s']:6.2f} s  RTF {s['rtf']:6.3f}  ({dep.elapsed_s:5.1f} s with "
          f"start-up)  identical {same is None}  coordinator link: sent {c.tx_bytes / 1e6:.2f} MB, "
          f"received {c.rx_bytes / 1e6:.2f} MB, tbf overlimits {c.overlimits}, drops {c.drops}  "
          f"load {'/'.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    return {"what": what, "wall_s": s["wall_time_s"], "rtf": s["rtf"], "elapsed_s": dep.elapsed_s,
            "identical": same is None, "difference": same, "coordinator_link": c._asdict(),
            "load": os.getloadavg()}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--duration", type=float, default=0.5, help="simulated seconds (default 0.5)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--machines", type=int, default=3, help="machines (default 3)")
    p.add_argument("--per-machine", type=int, default=2, help="agent processes on each (default 2)")
    p.add_argument("--rate", default="2mbit", help="the bandwidth limit, tc units (default 2mbit)")
    p.add_argument("--no-anchors", action="store_true",
                   help="skip the anchors on loopback: cosim deploy of as many processes, the plain barrier")
    p.add_argument("--json", default=None, help="also write the figures to this JSON file")
    args = p.parse_args(argv)
    why = unavailable(limit=True)
    if why is not None:
        print(f"netns_deploy: {why}", file=sys.stderr)
        return 2
    sets = [f"sim.duration={args.duration}"]
    rows = []
    with tempfile.TemporaryDirectory(prefix="netns-deploy-") as d:
        ref = run_inproc(Path(d) / "inproc", sets=sets, seed=args.seed)
        with namespaces(machines=args.machines) as topo:
            print(f"netns_deploy: {args.duration:g} s simulated, 1 ms windows, {args.machines} machines x "
                  f"{args.per_machine} agent processes, namespaces {topo.prefix}-*", flush=True)
            for what, rate in (("no limit", None), (f"limit {args.rate}", args.rate)):
                if rate is not None:
                    topo.limit(rate)
                dep = run_deployment(topo, Path(d) / what.replace(" ", "-"), sets=sets, seed=args.seed,
                                     per_machine=args.per_machine)
                if dep.code != 0 or not dep.summary.get("complete"):
                    print(f"netns_deploy: {what}: the deployment failed (exit {dep.code})\n{dep.log_tail()}",
                          file=sys.stderr)
                    return 3
                rows.append(_row(what, dep, differences(ref, dep.out)))
        if not args.no_anchors:
            n = args.machines * args.per_machine
            load = os.getloadavg()
            loop = _loopback_deploy(Path(d) / "loopback", sets=sets, seed=args.seed, processes=n)
            print(f"cosim deploy -P {n} on loopback: wall {loop['wall_time_s']:6.2f} s  RTF {loop['rtf']:6.3f}  "
                  f"load before {'/'.join(f'{x:.2f}' for x in load)}; the namespaces' run without limit at "
                  f"{rows[0]['rtf'] / loop['rtf']:.2f} x it", flush=True)
            rows.append({"what": "loopback deploy", "processes": n, "wall_s": loop["wall_time_s"],
                         "rtf": loop["rtf"], "load_before": load})
            b = _barrier(n)
            print(f"plain barrier  N={b.n} on loopback (router): {b.steps_per_s:.0f} steps/s, RTF(1 ms) "
                  f"{b.rtf_1ms:.3f}  load {'/'.join(f'{x:.2f}' for x in b.load)}; the namespaces' run "
                  f"without limit at {rows[0]['rtf'] / b.rtf_1ms:.2f} x it, the loopback deployment at "
                  f"{loop['rtf'] / b.rtf_1ms:.2f} x it", flush=True)
            rows.append({"what": "barrier", "n": b.n, "steps_per_s": b.steps_per_s, "rtf_1ms": b.rtf_1ms,
                         "load": b.load})
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0 if all(r.get("identical", True) for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
