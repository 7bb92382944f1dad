"""CPU time of a process's threads, by name (an agent process reports zenoh's)."""

from __future__ import annotations

import os
import threading


def threads_cpu() -> dict[str, float]:
    """CPU time (user and system) of this process's threads but the calling one, s, summed by
    thread name (zenoh's: ``rx-0``, ``tx-0``, ...), as Linux counts them (``/proc/self/task``, in
    clock ticks of 10 ms); empty where there is no such folder."""
    me = str(threading.get_native_id())
    tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    out: dict[str, float] = {}
    try:
        tasks = os.listdir("/proc/self/task")
    except OSError:
        return out
    for tid in tasks:
        if tid == me:
            continue
        try:
            with open(f"/proc/self/task/{tid}/stat") as f:
                stat = f.read()
        except OSError:  # the thread ended meanwhile
            continue
        name = stat[stat.index("(") + 1:stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2:].split()
        out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / tick  # utime, stime
    return out
