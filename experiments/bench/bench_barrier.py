"""The plain zenoh barrier: the anchor every deployment figure is a ratio to (prints figures).

N processes step together: at each step every process publishes one small message
(``--payload`` bytes, 16 by default) and waits for that step's message from every other
process before its next step. Nothing else: no simulation, no encoding, no
authentication; what is left is zenoh 1.x moving N messages per step and N Python
processes waking up for them. The thread settings are the project's: ``ZENOH_RUNTIME``
as cosim's sessions set it, express publishers with blocking congestion control, and
subscribers whose zenoh callback only hands the sample to a queue (``queue_handler``),
read by the process's main thread.

Two layouts, both loopback only with multicast scouting off and every endpoint explicit:

* ``router`` (the default): a zenoh router (``experiments/deploy/zrouter.py``) on
  ``tcp/127.0.0.1:<port>`` and N clients of it. Every message crosses two TCP hops
  (process -> router -> process), as a batch and an aggregate of ``cosim deploy`` do
  (agent processes are clients of the coordinator, a router), so the ratio of a
  deployment's rate to this one is what cosim adds on top of the same zenoh path.
* ``peer``: N peers, each listening on ``tcp/127.0.0.1:<port>`` and connecting to
  every lower-numbered one (a full mesh of N (N - 1) / 2 links): one hop, the least
  zenoh needs for a barrier, the anchor for agents that exchange batches peer to peer.

Steps per second are over ``--steps`` timed steps after ``--warmup`` untimed ones
(the slowest process's time: they end within one step of each other); RTF is that
rate times a 1 ms step (the rate at which a 1 ms window would run against the wall
clock). With each figure the CPU time per step and process (every thread of the process,
zenoh's included, and its main thread alone, mean over the processes): zenoh's own cost of
one put and one wake-up per step. The load average is printed with each figure. ``barrier()`` runs one
measurement from another benchmark (``import bench_barrier`` from this folder).

    python experiments/bench/bench_barrier.py                     # router, N = 2, 5, 10
    python experiments/bench/bench_barrier.py --mode both --steps 5000 --json barrier.json
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import shutil
import struct
import subprocess
import sys
import tempfile
import time
import uuid
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

try:  # cosim's zenoh session module, where cosim's sub-packages put it
    from cosim.net import zsession
except ImportError:  # before the move into sub-packages
    from cosim import zsession  # type: ignore[no-redef]

MODES = ("router", "peer")
HANDLERS = ("callback", "fifo")
ZROUTER = Path(__file__).resolve().parents[1] / "deploy" / "zrouter.py"
MSG = struct.Struct("<iiq")  # sender, heard from everyone (0/1), step (-1: a hello of the start)


@dataclass(frozen=True)
class BarrierResult:
    """One barrier measurement."""

    n: int  #: processes
    mode: str  #: router or peer
    steps: int  #: timed steps
    wall_s: float  #: wall time of the timed steps (the slowest process's), s
    load: tuple[float, float, float]  #: load average when it ended (1, 5, 15 min)
    cpu_s: float = 0.0  #: CPU time of the timed steps, all threads, mean over the processes, s
    main_cpu_s: float = 0.0  #: ... of the main (Python) thread alone, s

    @property
    def cpu_per_step_s(self) -> float:
        """CPU time per step and process, all threads (zenoh's included), s."""
        return self.cpu_s / self.steps

    @property
    def main_cpu_per_step_s(self) -> float:
        """CPU time per step and process of the main thread alone, s."""
        return self.main_cpu_s / self.steps

    @property
    def steps_per_s(self) -> float:
        return self.steps / self.wall_s

    @property
    def rtf_1ms(self) -> float:
        """Real-time factor of a 1 ms step: simulated seconds per wall second."""
        return self.steps_per_s * 1e-3


def barrier(n: int, steps: int = 3000, *, mode: str = "router", warmup: int = 300, payload: int = 16,
            timeout_s: float = 120.0, handler: str = "callback") -> BarrierResult:
    """Run the barrier of ``n`` processes (``n >= 2``) for ``warmup`` + ``steps`` steps
    of ``payload``-byte messages (at least 16) in ``mode`` (router or peer), each process
    taking them with ``handler`` (``callback``: cosim's, a zenoh callback that hands them
    to a queue; ``fifo``: a zenoh FIFO channel the main thread reads, no Python on
    zenoh's receive thread); every process it starts is gone when it returns.
    ``RuntimeError`` if a process fails or the whole run takes longer than ``timeout_s`` (s)."""
    if n < 2 or steps < 1 or warmup < 0 or payload < MSG.size or mode not in MODES or handler not in HANDLERS:
        raise ValueError(f"barrier needs n >= 2, steps >= 1, warmup >= 0, payload >= {MSG.size}, "
                         f"mode in {MODES}, handler in {HANDLERS}; got n={n}, steps={steps}, warmup={warmup}, "
                         f"payload={payload}, mode={mode!r}, handler={handler!r}")
    root = f"bench/barrier/{uuid.uuid4().hex[:12]}"
    env = {**os.environ}
    env.setdefault("ZENOH_RUNTIME", zsession.RUNTIME_ENV)
    procs: list[subprocess.Popen[str]] = []
    deadline = time.monotonic() + timeout_s
    with tempfile.TemporaryDirectory(prefix="barrier-") as tmp:
        try:
            if mode == "router":
                router = zsession.loopback(zsession.free_port())
                log = Path(tmp) / "router.log"
                procs.append(_spawn([sys.executable, str(ZROUTER), "--listen", router], log, env))
                _wait_ready(procs[0], log, deadline)
                sessions = [["--mode", "client", "--connect", router]] * n
            else:
                ends = [zsession.loopback(zsession.free_port()) for _ in range(n)]
                sessions = [["--mode", "peer", "--listen", ends[i],
                             *(a for e in ends[:i] for a in ("--connect", e))] for i in range(n)]
            workers = []
            for i in range(n):
                argv = [sys.executable, __file__, "worker", "--id", str(i), "--n", str(n), "--root", root,
                        "--steps", str(steps), "--warmup", str(warmup), "--payload", str(payload),
                        "--timeout", str(timeout_s), "--handler", handler, *sessions[i]]
                p = _spawn(argv, Path(tmp) / f"worker-{i}.log", env)
                procs.append(p)
                workers.append(p)
            res = [_result(p, Path(tmp) / f"worker-{i}.log", deadline) for i, p in enumerate(workers)]
        finally:
            _stop(procs)
    return BarrierResult(n, mode, steps, max(r["wall_s"] for r in res), os.getloadavg(),
                         sum(r["cpu_s"] for r in res) / n, sum(r["main_cpu_s"] for r in res) / n)


def _spawn(argv: list[str], log: Path, env: dict[str, str]) -> subprocess.Popen[str]:
    with log.open("w") as f:
        return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=f, stdin=subprocess.DEVNULL, text=True,
                                env=env)


def _wait_ready(p: subprocess.Popen[str], log: Path, deadline: float) -> None:
    """The router's ``zrouter: ready`` line (it prints it once listening)."""
    assert p.stdout is not None
    line = p.stdout.readline()  # the router prints this line or exits
    if not line.startswith("zrouter: ready"):
        p.wait(timeout=max(1.0, deadline - time.monotonic()))
        raise RuntimeError(f"the router did not start (exit {p.returncode}): {log.read_text().strip()}")


def _result(p: subprocess.Popen[str], log: Path, deadline: float) -> dict[str, float]:
    """A worker's timed wall and CPU times (``wall_s``, ``cpu_s``, ``main_cpu_s``), s, from the
    JSON line it prints at its end."""
    try:
        out, _ = p.communicate(timeout=max(1.0, deadline - time.monotonic()))
    except subprocess.TimeoutExpired:
        raise RuntimeError(f"a barrier process did not finish in time: {log.read_text().strip()}") from None
    if p.returncode != 0 or not out.strip():
        raise RuntimeError(f"a barrier process failed (exit {p.returncode}): {log.read_text().strip()}")
    got = json.loads(out.strip().splitlines()[-1])
    return {k: float(got[k]) for k in ("wall_s", "cpu_s", "main_cpu_s")}


def _stop(procs: list[subprocess.Popen[str]]) -> None:
    """Workers and router: SIGTERM, then SIGKILL whatever is still there after 5 s."""
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
        if p.stdout is not None:
            p.stdout.close()


# -- one process of the barrier ----------------------------------------------------------
def _worker(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="bench_barrier.py worker")
    p.add_argument("--id", type=int, required=True)
    p.add_argument("--n", type=int, required=True)
    p.add_argument("--root", required=True)
    p.add_argument("--steps", type=int, required=True)
    p.add_argument("--warmup", type=int, required=True)
    p.add_argument("--payload", type=int, required=True)
    p.add_argument("--timeout", type=float, required=True)
    p.add_argument("--handler", choices=HANDLERS, required=True)
    zsession.add_zenoh_arguments(p, mode="peer", listen=False, connect=False)
    args = p.parse_args(argv)
    q: Any = queue.SimpleQueue()
    import zenoh

    with zsession.open_session(zsession.spec_from_args(args)) as z:
        if args.handler == "fifo":
            sub = z.declare_subscriber(f"{args.root}/*", zenoh.handlers.FifoChannel(1 << 12))
            q = _Fifo(sub)
        else:
            sub = z.declare_subscriber(f"{args.root}/*", zsession.queue_handler(q, "step"))
        pub = z.declare_publisher(f"{args.root}/{args.id}", congestion_control=zenoh.CongestionControl.BLOCK,
                                  express=True)
        try:
            wall, cpu, main = _run(args, q, pub)
        finally:
            pub.undeclare()
            sub.undeclare()
    print(json.dumps({"id": args.id, "wall_s": wall, "cpu_s": cpu, "main_cpu_s": main}), flush=True)
    return 0


class _Fifo:
    """A FIFO channel's subscriber read as the queue is: polled for short waits (the start),
    blocking (zenoh's ``recv``, the GIL released) for the steps."""

    def __init__(self, sub: Any) -> None:
        self.sub = sub

    def get(self, timeout: float) -> zsession.Item:
        if timeout < 0.5:
            until = time.monotonic() + timeout
            while (sample := self.sub.try_recv()) is None:
                if time.monotonic() > until:
                    raise queue.Empty
                time.sleep(0.001)
        else:
            sample = self.sub.recv()
        return "step", str(sample.key_expr), sample.payload.to_bytes(), time.perf_counter()


def _run(args: argparse.Namespace, q: Any, pub: Any) -> tuple[float, float, float]:
    """The start (a handshake), then the steps; the wall time of the timed ones, and their
    CPU time (all threads of the process, and its main thread alone), s.

    The start: every process says hello every 10 ms, with a flag once it has heard
    from every other. A process starts stepping once every other has said it heard
    from everyone (by the flag, or by a step message, which only such a process
    sends): then every other receives from it, so its first step message is not lost."""
    me, n = args.id, args.n
    pad = bytes(args.payload - MSG.size)
    deadline = time.monotonic() + args.timeout
    heard: set[int] = set()
    full: set[int] = set()
    count: dict[int, int] = {}  # step -> messages of it received (another is at most one step ahead)
    current = -1  # the step this process is at (-1: the start)

    def take(item: zsession.Item) -> None:
        sender, flag, step = MSG.unpack_from(item[2])
        if sender == me:
            return  # our own publication, delivered to our own subscriber
        heard.add(sender)
        if flag:
            full.add(sender)
        if step > current + 1:  # it passed a step without this process's message of it
            raise RuntimeError(f"barrier process {me}: step {step} of process {sender} while at {current}")
        if step >= 0:
            count[step] = count.get(step, 0) + 1

    def get(timeout: float) -> None:
        if time.monotonic() > deadline:
            raise TimeoutError(f"barrier process {me}: stuck (heard {sorted(heard)}, full {sorted(full)}, "
                               f"steps {sorted(count)[:3]})")
        try:
            take(q.get(timeout=timeout))
        except queue.Empty:
            pass

    while len(full) < n - 1:
        pub.put(MSG.pack(me, int(len(heard) == n - 1), -1) + pad)
        until = time.monotonic() + 0.01
        while len(full) < n - 1 and time.monotonic() < until:
            get(0.01)
    t0 = c0 = m0 = 0.0
    for step in range(args.warmup + args.steps):
        if step == args.warmup:
            t0, c0, m0 = time.perf_counter(), time.process_time(), time.thread_time()
        current = step
        pub.put(MSG.pack(me, 1, step) + pad)
        while count.get(step, 0) < n - 1:
            get(1.0)
        del count[step]
    return time.perf_counter() - t0, time.process_time() - c0, time.thread_time() - m0


# -- the command -------------------------------------------------------------------------
def _uptime() -> str:
    if shutil.which("uptime"):
        return subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout.strip()
    return "load average: " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["worker"]:
        return _worker(argv[1:])
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", default="2,5,10", help="process counts (default 2,5,10)")
    p.add_argument("--mode", choices=(*MODES, "both"), default="router", help="layout (default router)")
    p.add_argument("--steps", type=int, default=3000, help="timed steps (default 3000)")
    p.add_argument("--warmup", type=int, default=300, help="untimed steps first (default 300)")
    p.add_argument("--payload", type=int, default=16, help="message size, bytes (default 16)")
    p.add_argument("--handler", default="callback", choices=(*HANDLERS, "both"),
                   help="how a process takes the messages: callback (cosim's: a zenoh callback hands them to a "
                        "queue), fifo (a zenoh FIFO channel read by the main thread), both (default callback)")
    p.add_argument("--json", default=None, help="also write the figures to this JSON file")
    args = p.parse_args(argv)
    try:
        counts = [int(x) for x in args.n.split(",")]
    except ValueError:
        p.error(f"--n must be comma-separated integers, got {args.n!r}")
    modes = MODES if args.mode == "both" else (args.mode,)
    print(f"bench_barrier: {args.steps} steps after {args.warmup}, {args.payload}-byte messages, "
          f"{os.cpu_count()} cores, python {sys.version.split()[0]}, ZENOH_RUNTIME "
          f"{os.environ.get('ZENOH_RUNTIME', zsession.RUNTIME_ENV)}", flush=True)
    handlers = HANDLERS if args.handler == "both" else (args.handler,)
    rows = []
    for mode, n, handler in ((m, k, h) for m in modes for k in counts for h in handlers):
        before = _uptime()
        try:
            r = barrier(n, args.steps, mode=mode, warmup=args.warmup, payload=args.payload, handler=handler)
        except (ValueError, RuntimeError) as e:
            print(f"bench_barrier: {e}", file=sys.stderr)
            return 2 if isinstance(e, ValueError) else 3
        print(f"{mode:<6} N={n:<3} {handler:<8} {r.steps_per_s:9.0f} steps/s  RTF(1 ms) {r.rtf_1ms:6.3f}  "
              f"wall {r.wall_s:6.2f} s  CPU {1e6 * r.cpu_per_step_s:5.0f} us per step and process "
              f"(main thread {1e6 * r.main_cpu_per_step_s:4.0f})   before: {before}", flush=True)
        rows.append({**asdict(r), "handler": handler, "steps_per_s": r.steps_per_s, "rtf_1ms": r.rtf_1ms,
                     "cpu_per_step_s": r.cpu_per_step_s, "main_cpu_per_step_s": r.main_cpu_per_step_s,
                     "uptime_before": before})
    print(f"after: {_uptime()}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
