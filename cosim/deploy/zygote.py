"""A warm parent for the agent processes of ``cosim deploy``: forked, not started.

Starting an agent process costs about a second of CPU before it does anything: the
interpreter, numpy and numba, and numba loading its cached kernels (half of it). On a
machine with fewer cores than processes that is paid P times over. ``cosim deploy``
starts one zygote instead (``python -m cosim.deploy.zygote``, in a process group of its
own), which pays it once, with the run's own configuration (and compiles the kernels
once for every process if numba's cache is out of date), and then forks each agent
process from itself: a child shares the loaded interpreter and kernels (copy on write)
and only opens its zenoh session, builds its part and joins.

The zygote never opens a zenoh session (zenoh's runtime does not survive a fork once
it runs: each child opens its own) and starts no thread, so it can fork at any time,
new lives after a crash fault included.

Its protocol, one JSON object per line on its stdin and stdout:

* in, first: ``{"secret": hex, "cfg": toml}`` (on the pipe: never on a command line,
  which any user can read, nor in the environment; the children inherit it in memory);
* out, while it compiles kernels (numba's cache missing or out of date):
  ``{"compiling": [done, total, name]}`` (:func:`radios.kernels.compiling`);
* out: ``{"ready": true, "compile_s": s}`` once warm (``s``: the seconds it took);
* in: ``{"fork": agents, "run_id", "spec", "startup_timeout_s", "life", "log", "priority"}``; out:
  ``{"pid": pid}`` of the child, which runs :func:`cosim.deploy.serve.serve` with its
  output in ``log``, in a process group of its own;
* out: ``{"exit": pid, "code": code}`` when a child ends (``-N``: killed by signal N);
* its stdin closing: it leaves once its children have all ended (it kills none).
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
import traceback
from pathlib import Path
from typing import IO, Any, NoReturn, cast

from cosim.net import zsession
from radios.kernels import CompileProgress

Cfg = dict[str, dict[str, Any]]


# -- the zygote ---------------------------------------------------------------------------
def _say(msg: dict[str, Any]) -> None:
    os.write(1, (json.dumps(msg) + "\n").encode())


def _first_line() -> bytes:
    """The first line of stdin, read from its descriptor (nothing read ahead into a buffer)."""
    out = b""
    while not out.endswith(b"\n"):
        b = os.read(0, 1)
        if not b:
            break
        out += b
    return out


def _child(req: dict[str, Any], secret: bytes) -> NoReturn:
    """In a forked child: become the agent process ``req`` asks for, then exit."""
    code = 1
    try:
        os.setpgid(0, 0)
        signal.set_wakeup_fd(-1)
        for s in (signal.SIGINT, signal.SIGTERM, signal.SIGCHLD):
            signal.signal(s, signal.SIG_DFL)
        log = os.open(req["log"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.dup2(log, 1)
        os.dup2(log, 2)
        os.closerange(3, 1 << 16)  # the zygote's pipes and files are not this process's
        from cosim.deploy.serve import serve

        if req.get("priority") is not None:  # before zenoh's threads start: they inherit it
            from cosim.deploy.realtime import raise_priority

            raise_priority(int(req["priority"]))
        sp = req["spec"]
        spec = zsession.SessionSpec(mode=sp["mode"], connect=tuple(sp["connect"]), listen=tuple(sp["listen"]),
                                    config_file=sp["config_file"], cfg=tuple(sp["cfg"]),
                                    connect_timeout_s=float(sp["connect_timeout_s"]))
        code = serve(list(req["fork"]), req["run_id"], spec, secret, float(req["startup_timeout_s"]),
                     int(req["life"]), False)
    except BaseException:  # whatever happens, the child must not return into the zygote's loop
        traceback.print_exc()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


def _reap(children: set[int]) -> None:
    while children:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        children.discard(pid)
        _say({"exit": pid, "code": os.waitstatus_to_exitcode(status)})


def main() -> int:
    """The zygote (``python -m cosim.deploy.zygote``)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C is for the launcher, which stops the run
    first = json.loads(_first_line())
    secret = bytes.fromhex(first["secret"])
    import tomllib

    from cosim import config
    from cosim.deploy import warm

    took = warm.warm_up(config.resolve(tomllib.loads(first["cfg"])),
                        lambda done, total, name: _say({"compiling": [done, total, name]}))
    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_w, False)
    signal.set_wakeup_fd(wake_w)
    signal.signal(signal.SIGCHLD, lambda *_: None)  # wakes the select below through the pipe
    _say({"ready": True, "compile_s": took})
    children: set[int] = set()
    listening, buf = True, b""
    while listening or children:
        ready, _, _ = select.select([0, wake_r] if listening else [wake_r], [], [], 1.0)
        if wake_r in ready:
            os.read(wake_r, 4096)
        _reap(children)
        if 0 not in ready:
            continue
        data = os.read(0, 1 << 16)
        if not data:
            listening = False
            continue
        buf += data
        while b"\n" in buf:
            line, buf = buf.split(b"\n", 1)
            req = json.loads(line)
            sys.stdout.flush()
            pid = os.fork()
            if pid == 0:
                _child(req, secret)
            children.add(pid)
            _say({"pid": pid})
    return 0


# -- the launcher's side ----------------------------------------------------------------------
class Zygote:
    """The zygote of one deployment, from the launcher's side (a context manager):
    ``secret``, the configuration ``cfg`` to warm up with; its messages go to ``log``;
    ``on_compile`` is told of each kernel it compiles (see :func:`radios.kernels.compiling`)."""

    def __init__(self, secret: bytes, cfg: Cfg, log: Path, on_compile: CompileProgress | None = None) -> None:
        from cosim import config

        self._log: IO[bytes] = log.open("wb")
        self.proc = subprocess.Popen([sys.executable, "-m", "cosim.deploy.zygote"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=self._log, process_group=0)
        self._in = cast(IO[bytes], self.proc.stdin)  # both pipes, as asked
        self._out = cast(IO[bytes], self.proc.stdout)
        self._send({"secret": secret.hex(), "cfg": config.dumps(cfg)})
        self._buf = b""
        self.exits: dict[int, int] = {}  #: pid -> exit code of the children that ended
        self._ready = False
        self._pids: list[int] = []
        self.on_compile = on_compile
        self.compile_s = 0.0  #: how long it took to get warm (loading or compiling the kernels), s
        self._compiled = 0  # kernels compiled so far (each one is progress towards ready)

    def _send(self, msg: dict[str, Any]) -> None:
        self._in.write((json.dumps(msg) + "\n").encode())
        self._in.flush()

    def pump(self, timeout: float) -> bool:
        """Take what the zygote said within ``timeout`` s; False once it is gone."""
        fd = self._out.fileno()
        ready, _, _ = select.select([fd], [], [], max(0.0, timeout))
        if not ready:
            return True
        data = os.read(fd, 1 << 16)
        if not data:
            return False
        self._buf += data
        while b"\n" in self._buf:
            line, self._buf = self._buf.split(b"\n", 1)
            msg = json.loads(line)
            if "exit" in msg:
                self.exits[int(msg["exit"])] = int(msg["code"])
            elif "pid" in msg:
                self._pids.append(int(msg["pid"]))
            elif "compiling" in msg:
                done, total, name = msg["compiling"]
                self._compiled = int(done)
                if self.on_compile is not None:
                    self.on_compile(int(done), int(total), str(name))
            elif msg.get("ready"):
                self._ready = True
                self.compile_s = float(msg.get("compile_s", 0.0))
        return True

    def wait_ready(self, timeout: float) -> None:
        """Until the zygote is warm: within ``timeout`` s, or of the last kernel it compiled
        (compiling them when numba's cache is missing or stale takes 10 to 20 s in all,
        much more on a loaded machine)."""
        from cosim.deploy.protocol import DeployError

        deadline = time.monotonic() + timeout
        while not self._ready:
            compiled = self._compiled
            if not self.pump(deadline - time.monotonic()) or time.monotonic() > deadline:
                raise DeployError(f"the agent processes' zygote did not get ready within {timeout:g} s "
                                  f"(exit code {self.proc.poll()}; see {self._log.name})")
            if self._compiled > compiled:
                deadline = time.monotonic() + timeout

    def fork(self, agents: list[int], run_id: str, spec: zsession.SessionSpec, startup_timeout_s: float,
             life: int, log: Path, priority: int | None = None) -> Child:
        """A new agent process (its handle, as :class:`subprocess.Popen` would give);
        ``priority``: its SCHED_FIFO priority (:func:`cosim.deploy.realtime.raise_priority`)."""
        import dataclasses

        self._send({"fork": agents, "run_id": run_id, "spec": dataclasses.asdict(spec),
                    "startup_timeout_s": startup_timeout_s, "life": life, "log": str(log), "priority": priority})
        n = len(self._pids)
        deadline = time.monotonic() + 30.0
        while len(self._pids) == n:
            if not self.pump(deadline - time.monotonic()) or time.monotonic() > deadline:
                from cosim.deploy.protocol import DeployError

                raise DeployError(f"the agent processes' zygote did not fork (see {self._log.name})")
        return Child(self, self._pids[n])

    def close(self, timeout: float = 5.0) -> None:
        """Let the zygote go (it leaves once its children have ended; killed after ``timeout`` s)."""
        if not self._in.closed:
            self._in.close()
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._out.close()
        self._log.close()


class Child:
    """A forked agent process, with the part of :class:`subprocess.Popen` a launcher uses:
    its exit code comes from the zygote (its parent)."""

    def __init__(self, zygote: Zygote, pid: int) -> None:
        self.zygote = zygote
        self.pid = pid
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            self.zygote.pump(0.0)
            self.returncode = self.zygote.exits.get(self.pid)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            left = 1.0 if deadline is None else deadline - time.monotonic()
            if left <= 0:
                raise subprocess.TimeoutExpired(f"agent process {self.pid}", timeout or 0.0)
            if not self.zygote.pump(min(left, 1.0)) and self.poll() is None:
                raise subprocess.TimeoutExpired(f"agent process {self.pid} (its zygote is gone)", timeout or 0.0)
        return cast(int, self.returncode)

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


if __name__ == "__main__":
    sys.exit(main())
