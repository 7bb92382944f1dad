"""The agent process's one entry, called by both ``cosim agent`` (:mod:`cosim.cli.agent`,
once its flags are checked) and the zygote's forked children (:mod:`cosim.deploy.zygote`):
an :class:`~cosim.deploy.agent.AgentProcess` run to its end, with its exit code and its
one-line errors as the command says them.

``COSIM_AGENT_PROFILE=DIR`` profiles the process into ``DIR/agent-<p>.prof`` (cProfile; wall
time, or with ``COSIM_AGENT_PROFILE_CPU=1`` the CPU time of all its threads, ``=thread`` of
the simulation's thread alone).
"""

from __future__ import annotations

import os

from cosim import errors
from cosim.deploy.agent import AgentProcess
from cosim.deploy.protocol import DeployError
from cosim.net import zsession
from cosim.net.zsession import SessionError


def serve(agents: list[int], run_id: str, spec: zsession.SessionSpec, secret: bytes, startup_timeout_s: float,
          life: int, quiet: bool) -> int:
    """Run one agent process of run ``run_id`` to its end (``startup_timeout_s``: s; ``life``:
    its life, 0 the first; ``quiet``: no messages): its exit code (:mod:`cosim.errors`), its
    errors said on stderr as one line. Its flags are checked by the caller."""
    from rich.console import Console

    err = Console(stderr=True)

    def log(msg: str) -> None:
        if not quiet:
            err.print(msg, highlight=False)

    proc = AgentProcess(agents, run_id, spec, secret=secret, startup_timeout_s=startup_timeout_s, log=log,
                        life=life)
    try:
        prof_dir = os.environ.get("COSIM_AGENT_PROFILE")  # a folder: profile each agent process there
        if not prof_dir:
            return proc.run()
        import cProfile
        import time

        # COSIM_AGENT_PROFILE_CPU=1: CPU time of all its threads (what the processes cost the machine),
        # =thread: of the simulation's thread alone; else wall time
        clock = {"": time.perf_counter, "thread": time.thread_time}.get(os.environ.get("COSIM_AGENT_PROFILE_CPU", ""),
                                                                        time.process_time)
        prof = cProfile.Profile(clock)
        try:
            return prof.runcall(proc.run)
        finally:
            prof.dump_stats(os.path.join(prof_dir, f"agent-{proc.proc}.prof"))
    except (DeployError, SessionError) as e:
        return errors.fail("cosim agent", str(e), errors.MIDDLEWARE)
    except KeyboardInterrupt:
        return errors.fail("cosim agent", "interrupted", errors.INTERRUPTED)
