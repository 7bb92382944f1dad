"""Bad input is one clear line on stderr and exit code 2, with nothing run or written.

Every case is a real invocation of the ``cosim`` command line: ``cosim.cli.main`` in
process with stderr captured (what the console script runs), and a handful as
``python -m cosim`` subprocesses for what only a subprocess shows (stderr that is
not a terminal and a narrow ``COLUMNS``, where rich used to hard-wrap, and the
interpreter's own exit code). Each case asserts exit 2, exactly one line on stderr
that names the key or flag and the value, no traceback, and that nothing was
created in the working directory (where ``--out`` points and where the default
output folders ``runs/`` and ``sweeps/`` would go).

The warnings (allowed, probably not meant) are printed once each and the run goes
on; a large run's estimate is announced before it starts.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cosim.cli import main

ROOT = Path(__file__).parents[2]
LONG_ID = "a" * 65

#: (argv, environment, what the one line must contain); ``{inp}`` is the folder of the
#: input files (see ``inputs``), ``{out}`` an --out folder inside the working directory
Case = tuple[list[str], dict[str, str], tuple[str, ...]]


def _run(*sets: str) -> list[str]:
    out = ["run", "--quiet", "--no-figures", "--out", "{out}"]
    for s in sets:
        out += ["--set", s]
    return out


def _summary_with(**changes: Any) -> Callable[[bytes], bytes]:
    """A tampering of ``summary.json``: its keys set to ``changes`` (dotted keys reach into objects)."""
    def tamper(data: bytes) -> bytes:
        s = json.loads(data)
        for key, value in changes.items():
            *path, last = key.split("__")
            body = s
            for part in path:
                body = body.setdefault(part, {})
            body[last] = value
        return json.dumps(s).encode()
    return tamper


def _npz(**arrays: Any) -> Callable[[bytes], bytes]:
    """A tampering of ``timeseries.npz``: the real arrays with ``arrays`` changed (None: dropped)."""
    def tamper(data: bytes) -> bytes:
        with np.load(io.BytesIO(data)) as z:
            ts = {k: z[k] for k in z.files}
        ts.update({k: v for k, v in arrays.items() if v is not None})
        for k in (k for k, v in arrays.items() if v is None):
            del ts[k]
        buf = io.BytesIO()
        np.savez(buf, **ts)
        return buf.getvalue()
    return tamper


def _pickled(data: bytes) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, t=np.array([{"a": 1}], dtype=object))  # an object array: numpy pickles it
    return buf.getvalue()


#: a run folder with one file tampered: name -> (file, its new bytes from the real ones, what the line says)
TAMPERED: dict[str, tuple[str, Callable[[bytes], bytes], tuple[str, ...]]] = {
    "summary-not-json": ("summary.json", lambda b: b"{oops", ("not valid JSON",)),
    "summary-list": ("summary.json", lambda b: b"[1, 2]", ("JSON list", "not an object")),
    "summary-binary": ("summary.json", lambda b: bytes(range(256)), ("not text",)),
    "summary-empty": ("summary.json", lambda b: b"", ("not valid JSON",)),
    "sim-time-null": ("summary.json", _summary_with(sim_time_s=None), ("sim_time_s = null",)),
    "sim-time-text": ("summary.json", _summary_with(sim_time_s="soon"), ('sim_time_s = "soon"',)),
    "sim-time-negative": ("summary.json", _summary_with(sim_time_s=-1), ("sim_time_s = -1",)),
    "packets-list": ("summary.json", _summary_with(packets=[1]), ("packets = [1]",)),
    "packets-by-cause": ("summary.json", _summary_with(packets__lost_by_cause=3), ("packets.lost_by_cause = 3",)),
    "faults-list": ("summary.json", _summary_with(faults=[]), ("faults = []",)),
    "events-not-list": ("summary.json", _summary_with(faults__events=5), ("faults.events = 5",)),
    "event-t-null": ("summary.json", _summary_with(faults__events=[{"t": None}]), ("faults.events[0].t = null",)),
    "injected-effects": ("summary.json", _summary_with(faults__injected=[{"kind": "crash", "effects": 1}]),
                         ("faults.injected[0].effects = 1",)),
    "config-not-toml": ("config.toml", lambda b: b"[sim\n", ("not valid TOML",)),
    "config-binary": ("config.toml", lambda b: bytes(range(256)), ("not text",)),
    "npz-pickled": ("timeseries.npz", _pickled, ("pickled objects",)),
    "npz-truncated": ("timeseries.npz", lambda b: b[:len(b) // 2], ("not an npz archive",)),
    "npz-empty": ("timeseries.npz", lambda b: b"", ("not an npz archive",)),
    "npz-text": ("timeseries.npz", lambda b: b"hello", ("not an npz archive",)),
    "npz-one-array": ("timeseries.npz", lambda b: _npy(np.zeros(3)), ("single array",)),
    "npz-no-positions": ("timeseries.npz", _npz(positions=None), ("lacks positions",)),
    "npz-positions-shape": ("timeseries.npz", _npz(positions=np.zeros((2, 3))), ("positions of shape (2, 3)",)),
    "npz-t-text": ("timeseries.npz", _npz(t=np.array(["a"])), ("t of type <U1",)),
    "npz-t-nan": ("timeseries.npz", _npz(t=np.full(6, np.nan)), ("t holding nan", "finite")),
    "npz-link-i-range": ("timeseries.npz", lambda b: _npz(link_i=_links(b) + 99)(b), ("link_i outside [0, 10)",)),
}


#: a run folder with one file replaced by a symbolic link to a copy of it outside the folder
#: (``*-link``: never followed), or by a FIFO (``*-fifo``: never waited on): name -> (file, what the line says)
REPLACED: dict[str, tuple[str, str]] = {
    **{f"{k}-link": (f, "symbolic link") for k, f in (("summary", "summary.json"), ("config", "config.toml"),
                                                     ("npz", "timeseries.npz"))},
    **{f"{k}-fifo": (f, "not a regular file") for k, f in (("summary", "summary.json"), ("npz", "timeseries.npz"))},
}


def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


def _links(data: bytes) -> np.ndarray:
    with np.load(io.BytesIO(data)) as z:
        return np.asarray(z["link_i"])


CONFIG: dict[str, Case] = {
    # configuration keys and values (--set)
    "seed-huge": (_run("run.seed=99999999999999999999"), {}, ("run.seed", "99999999999999999999")),
    "seed-negative": (_run("run.seed=-1"), {}, ("run.seed", "-1")),
    "seed-2**63": (["run", "--seed", "9223372036854775808", "--out", "{out}"], {}, ("--seed", "9223372036854775808")),
    "seed-float": (_run("run.seed=1.5"), {}, ("run.seed", "1.5")),
    "dt-negative": (_run("sim.dt=-1"), {}, ("sim.dt", "-1")),
    "dt-zero": (_run("sim.dt=0"), {}, ("sim.dt", "0")),
    "duration-nan": (_run("sim.duration=nan"), {}, ("sim.duration", "nan")),
    "duration-inf": (_run("sim.duration=inf"), {}, ("sim.duration", "inf")),
    "duration-1e12": (_run("sim.duration=1e12"), {}, ("sim.duration", "1000000000000.0", "sim.sample_interval")),
    "duration-below-dt": (_run("sim.duration=0.0001"), {}, ("sim.duration", "0.0001")),
    "sample-not-whole": (_run("sim.sample_interval=0.0015"), {}, ("sim.sample_interval", "0.0015", "whole")),
    "sample-below-dt": (_run("sim.sample_interval=0.0005"), {}, ("sim.sample_interval", "0.0005")),
    "transport": (_run("sim.transport=carrier-pigeon"), {}, ("sim.transport", "carrier-pigeon")),
    "grid-100000": (_run("scenario.name=grid", "scenario.n=100000"), {}, ("scenario.n", "100000", "GiB")),
    "chain-n-huge": (_run("scenario.name=chain", "scenario.n=1000000000"), {}, ("scenario.n", "1000000000")),
    "n-one": (_run("scenario.name=chain", "scenario.n=1"), {}, ("scenario.n", "1")),
    "n-float": (_run("scenario.n=2.5"), {}, ("scenario.n", "2.5")),
    "scenario-name": (_run("scenario.name=ring"), {}, ("scenario.name", "ring")),
    "one-position": (_run("scenario.name=custom", "scenario.positions=[[0, 0]]"), {}, ("scenario.positions", "1")),
    "same-positions": (_run("scenario.name=custom", "scenario.positions=[[5, 0], [5, 0]]"), {},
                       ("scenario.positions", "[5.0, 0.0]")),
    "position-text": (_run("scenario.name=custom", "scenario.positions=[[0, 'a'], [1, 1]]"), {},
                      ("scenario.positions", "'a'")),
    "beacon-not-whole": (_run("radio.beacon_hz=300"), {}, ("radio.beacon_hz", "300")),
    "beacon-too-fast": (_run("radio.beacon_hz=5000"), {}, ("radio.beacon_hz", "5000")),
    "loss-above-one": (_run("radio.extra_loss=1.5"), {}, ("radio.extra_loss", "1.5")),
    "preset": (_run("radio.preset=5g"), {}, ("radio.preset", "5g")),
    "normal-jitter-std": (_run("radio.delay_kind=normal", "radio.jitter_ms=4"), {}, ("radio.jitter_std_ms", "0.0")),
    "j-source": (_run("esc.j_source=telepathy"), {}, ("esc.j_source", "telepathy")),
    "dither-too-fast": (_run("esc.omega0=4000"), {}, ("esc.omega0", "4000")),
    "rhat-bounds": (_run("esc.rhat_max=0.5"), {}, ("esc.rhat_max", "0.5")),
    "freq-spread": (_run("esc.freq_spread=1"), {}, ("esc.freq_spread", "1")),
    "mu-text": (_run("control.mu=fast"), {}, ("control.mu", "fast")),
    "bool-as-int": (_run("control.extrapolate=1"), {}, ("control.extrapolate", "1")),
    "alpha-zero": (_run("estimator.alpha=0"), {}, ("estimator.alpha", "0")),
    "window-zero": (_run("estimator.window=0"), {}, ("estimator.window", "0")),
    "fixed-no-links": (_run("neighbours.rule=fixed"), {}, ("neighbours.rule", "fixed")),
    "link-out-of-range": (_run("neighbours.rule=fixed", "neighbours.links=[[0, 99]]"), {},
                          ("neighbours.links", "[0, 99]")),
    "seek-age-negative": (_run("neighbours.seek_age=-1"), {}, ("neighbours.seek_age", "-1")),
    "arena-negative": (_run("defence.arena_m=-1"), {}, ("defence.arena_m", "-1")),
    "r-min-zero": (_run("channel.r_min=0"), {}, ("channel.r_min", "0")),
    "timeout-zero": (_run("deploy.timeout_s=0"), {}, ("deploy.timeout_s", "0")),
    "unknown-section": (_run("nosuch.key=1"), {}, ("nosuch", "1")),
    "unknown-key": (_run("sim.speed=3"), {}, ("sim.speed", "3")),
    "set-no-equals": (_run("sim.duration"), {}, ("--set", "sim.duration")),
    "set-four-parts": (_run("a.b.c.d=1"), {}, ("--set", "a.b.c.d")),
    "set-three-parts-unknown-table": (_run("radio.macc.kind=1"), {}, ("radio.macc.kind",)),
    "mac-slot-zero": (_run("radio.mac.slot_ms=0"), {}, ("radio.mac.slot_ms", "0")),
    "mac-schedule-stranger": (_run('radio.mac.kind="tdma"', "radio.mac.schedule=[[0], [12]]"), {},
                              ("radio.mac.schedule", "agent 12")),
    "mac-window-long": (["deploy", "--set", 'radio.mac.kind="csma"', "--lookahead-ms", "2", "--out", "{out}"], {},
                        ("--lookahead-ms", "radio.mac.kind = 'csma'")),
    "shadowing-negative": (_run("radio.shadowing.sigma_db=-3"), {}, ("radio.shadowing.sigma_db", "-3")),
    # numbers out of every key's range (issue 25): the key set, never a traceback or a folder
    "duration-1e306": (_run("sim.duration=1e306"), {}, ("sim.duration", "1e+306", "out of range")),
    "dt-subnormal": (_run("sim.dt=1e-320"), {}, ("sim.dt", "1e-320", "out of range")),
    "file-duration-1e308": (["run", "{inp}/huge_duration.toml", "--out", "{out}"], {},
                            ("sim.duration", "1e+308", "out of range")),
    "beacon-1e-300": (_run("radio.beacon_hz=1e-300"), {}, ("radio.beacon_hz", "1e-300")),
    "r-x-1e308": (_run("channel.r_x=1e308"), {}, ("channel.r_x", "1e+308")),
    "chain-spacing-1e308": (_run("scenario.name=chain", "scenario.spacing=1e308"), {}, ("scenario.spacing", "1e+308")),
    "position-1e300": (_run("scenario.name=custom", "scenario.positions=[[1e300, 0], [0, 0]]"), {},
                       ("scenario.positions", "1e+300")),
    "beacon-ticks-beyond": (_run("radio.beacon_hz=1e-12", "sim.dt=1e-9"), {},
                            ("radio.beacon_hz", "1e-12", "ticks", "sim.dt")),
    "external-not-deployed": (_run("scenario.external=[9]"), {}, ("scenario.external", "[9]")),
    "out-name-too-long": (["run", "--out", "a" * 300], {}, ("output folder", "a" * 300, "too long")),
    "run-live-wait-negative": (["run", "--live-wait", "-5", "--out", "{out}"], {}, ("--live-wait", "-5")),
    "run-live-wait-nan": (["run", "--live-wait", "nan", "--out", "{out}"], {}, ("--live-wait", "nan")),
    "deploy-live-wait-negative": (["deploy", "--live-wait", "-5", "--out", "{out}"], {}, ("--live-wait", "-5")),
    "deploy-listen-octets": (["deploy", "--listen", "tcp/999.1.1.1:99999", "--out", "{out}"], {},
                             ("--listen", "tcp/999.1.1.1:99999")),
    "deploy-listen-octet": (["deploy", "--listen", "tcp/999.1.1.1:7447", "--out", "{out}"], {},
                            ("--listen", "tcp/999.1.1.1:7447", "999")),
    "deploy-listen-port": (["deploy", "--listen", "tcp/127.0.0.1:99999", "--out", "{out}"], {},
                           ("--listen", "tcp/127.0.0.1:99999", "port")),
    "coordinator-listen-port": (["coordinator", "--listen", "tcp/127.0.0.1:65536", "--out", "{out}"], {},
                                ("--listen", "tcp/127.0.0.1:65536", "port")),
    "agent-connect-port-0": (["agent", "--agents", "0", "--run-id", "r", "--connect", "tcp/127.0.0.1:0"], {},
                             ("--connect", "tcp/127.0.0.1:0", "port")),
    # configuration files
    "file-binary": (["run", "{inp}/binary.toml", "--out", "{out}"], {}, ("{inp}/binary.toml", "binary")),
    "file-directory": (["run", "{inp}/folder", "--out", "{out}"], {}, ("{inp}/folder", "directory")),
    "file-missing": (["run", "{inp}/missing.toml", "--out", "{out}"], {}, ("{inp}/missing.toml", "not found")),
    "file-not-toml": (["run", "{inp}/broken.toml", "--out", "{out}"], {}, ("{inp}/broken.toml", "TOML")),
    "file-section-not-table": (["run", "{inp}/section.toml", "--out", "{out}"], {}, ("sim", "3")),
    "file-top-level-key": (["run", "{inp}/toplevel.toml", "--out", "{out}"], {}, ("colour", "blue")),
    "file-faults-not-list": (["run", "{inp}/faults_scalar.toml", "--out", "{out}"], {}, ("faults", "3")),
    "file-fault-kind": (["run", "{inp}/fault_kind.toml", "--out", "{out}"], {}, ("faults[0].kind", "meteor")),
    "file-fault-agent": (["run", "{inp}/fault_agent.toml", "--out", "{out}"], {}, ("faults[0].agent", "99")),
    # flags of every command
    "run-seed-text": (["run", "--seed", "x", "--out", "{out}"], {}, ("--seed", "'x'")),
    "run-unknown-flag": (["run", "--colour=blue"], {}, ("--colour=blue",)),
    "unknown-command": (["launch"], {}, ("COMMAND", "launch")),
    "config-readme-no-markers": (["config", "--write-readme", "{inp}/nomarkers.md"], {},
                                 ("--write-readme", "{inp}/nomarkers.md", "markers")),
    "config-readme-missing": (["config", "--write-readme", "{inp}/missing.md"], {},
                              ("--write-readme", "{inp}/missing.md")),
    "config-readme-folder": (["config", "--write-readme", "{inp}/folder"], {}, ("--write-readme", "{inp}/folder")),
    "config-bad-value": (["config", "--set", "sim.dt=-1"], {}, ("sim.dt", "-1")),
    "deploy-processes-0": (["deploy", "-P", "0", "--out", "{out}"], {}, ("--processes", "0")),
    "deploy-processes-neg": (["deploy", "-P", "-1", "--out", "{out}"], {}, ("--processes", "-1")),
    "deploy-processes-11": (["deploy", "-P", "11", "--out", "{out}"], {}, ("--processes", "11")),
    "deploy-processes-text": (["deploy", "-P", "two", "--out", "{out}"], {}, ("--processes", "two")),
    "run-realtime-0": (["run", "--realtime", "0", "--out", "{out}"], {}, ("--realtime", "0.0")),
    "run-realtime-nan": (["run", "--realtime", "nan", "--out", "{out}"], {}, ("--realtime", "nan")),
    "deploy-realtime-0": (["deploy", "--realtime", "0", "--out", "{out}"], {}, ("--realtime", "0.0")),
    "deploy-realtime-neg": (["deploy", "--realtime", "-2", "--out", "{out}"], {}, ("--realtime", "-2.0")),
    "deploy-lookahead-long": (["deploy", "--lookahead-ms", "5", "--out", "{out}"], {}, ("--lookahead-ms", "5 ms")),
    "deploy-lookahead-neg": (["deploy", "--lookahead-ms", "-5", "--out", "{out}"], {}, ("--lookahead-ms", "-5.0")),
    "deploy-lookahead-nan": (["deploy", "--lookahead-ms", "nan", "--out", "{out}"], {}, ("--lookahead-ms", "nan")),
    "deploy-lookahead-part": (["deploy", "--lookahead-ms", "2.5", "--set", "radio.latency_ms=5", "--out", "{out}"],
                              {}, ("--lookahead-ms", "2.5")),
    "deploy-run-id-65": (["deploy", "--run-id", LONG_ID, "--out", "{out}"], {}, ("--run-id", LONG_ID)),
    "deploy-run-id-slash": (["deploy", "--run-id", "a/b", "--out", "{out}"], {}, ("--run-id", "'a/b'")),
    "deploy-run-id-empty": (["deploy", "--run-id", "", "--out", "{out}"], {}, ("--run-id", "''")),
    "deploy-seed-2**63": (["deploy", "--seed", "9223372036854775808", "--out", "{out}"], {},
                          ("--seed", "9223372036854775808")),
    "deploy-crash-realtime": (["deploy", "{inp}/crash.toml", "--realtime", "--out", "{out}"], {},
                              ("--realtime", "crash")),
    "deploy-crash-restart-soon": (["deploy", "{inp}/crash.toml", "--set", "radio.latency_ms=10", "--out", "{out}"],
                                  {}, ("faults[0]", "0.105")),
    "deploy-crash-twice": (["deploy", "{inp}/crash_twice.toml", "-P", "3", "--out", "{out}"], {},
                           ("faults[1]", "agent 3")),
    "deploy-secret-out-exists": (["deploy", "--secret-out", "{inp}/broken.toml", "--out", "{out}"], {},
                                 ("--secret-out", "{inp}/broken.toml", "it exists")),
    "deploy-secret-out-no-folder": (["deploy", "--secret-out", "{inp}/none/secret", "--out", "{out}"], {},
                                    ("--secret-out", "no folder {inp}/none")),
    "coordinator-processes-0": (["coordinator", "--processes", "0", "--out", "{out}"], {}, ("--processes", "0")),
    "coordinator-run-id-stars": (["coordinator", "--run-id", "**", "--out", "{out}"], {}, ("--run-id", "'**'")),
    "coordinator-realtime-0": (["coordinator", "--realtime", "0", "--out", "{out}"], {}, ("--realtime", "0.0")),
    "coordinator-config-missing": (["coordinator", "--config", "{inp}/missing.json5", "--out", "{out}"], {},
                                   ("--config", "{inp}/missing.json5")),
    "coordinator-config-broken": (["coordinator", "--config", "{inp}/broken.json5", "--out", "{out}"], {},
                                  ("--config", "{inp}/broken.json5")),
    "coordinator-cfg-no-colon": (["coordinator", "--cfg", "novalue", "--out", "{out}"], {}, ("--cfg", "novalue")),
    "coordinator-cfg-unknown": (["coordinator", "--cfg", "nosuch/key:1", "--out", "{out}"], {},
                                ("--cfg", "nosuch/key:1")),
    "coordinator-listen-bad": (["coordinator", "--listen", "here", "--out", "{out}"], {}, ("--listen", "here")),
    "coordinator-mode": (["coordinator", "--mode", "boss", "--out", "{out}"], {}, ("--mode", "boss")),
    "agent-agents-text": (["agent", "--agents", "x", "--run-id", "r"], {}, ("--agents", "'x'")),
    "agent-agents-reversed": (["agent", "--agents", "5-2", "--run-id", "r"], {}, ("--agents", "5-2")),
    "agent-agents-twice": (["agent", "--agents", "0,0", "--run-id", "r"], {}, ("--agents", "[0, 0]")),
    "agent-agents-empty": (["agent", "--agents", ",", "--run-id", "r"], {}, ("--agents", "at least one")),
    "agent-run-id": (["agent", "--agents", "0", "--run-id", "a/b"], {}, ("--run-id", "'a/b'")),
    "agent-startup-timeout": (["agent", "--agents", "0", "--run-id", "r", "--startup-timeout", "0"], {},
                              ("--startup-timeout", "0")),
    "agent-life": (["agent", "--agents", "0", "--run-id", "r", "--life", "-1"], {}, ("--life", "-1")),
    "agent-connect-bad": (["agent", "--agents", "0", "--run-id", "r", "--connect", "nowhere"], {},
                          ("--connect", "nowhere")),
    "sweep-grid-value": (["sweep", "--grid", "sim.dt=0.001,-1", "--out", "{out}"], {}, ("sim.dt", "-1")),
    "sweep-grid-sample": (["sweep", "--grid", "sim.sample_interval=0.01,0.0015", "--out", "{out}"], {},
                          ("sim.sample_interval", "0.0015")),
    "sweep-grid-seed-value": (["sweep", "--grid", "run.seed_x=1", "--out", "{out}"], {}, ("run.seed_x", "1")),
    "sweep-grid-no-equals": (["sweep", "--grid", "sim.dt", "--out", "{out}"], {}, ("--grid", "sim.dt")),
    "sweep-grid-repeat": (["sweep", "--grid", "sim.duration=1,1", "--out", "{out}"], {}, ("sim.duration", "1")),
    "sweep-seeds-0": (["sweep", "--seeds", "0", "--out", "{out}"], {}, ("--seeds", "0")),
    "sweep-seeds-beyond": (["sweep", "--seed", "9223372036854775807", "--seeds", "2", "--out", "{out}"], {},
                           ("--seeds", "9223372036854775807")),
    "sweep-jobs-0": (["sweep", "--jobs", "0", "--out", "{out}"], {}, ("--jobs", "0")),
    "sweep-file-binary": (["sweep", "{inp}/binary.toml", "--out", "{out}"], {}, ("{inp}/binary.toml",)),
    "sweep-file-grid": (["sweep", "{inp}/sweep_bad.toml", "--out", "{out}"], {}, ("radio.extra_loss", "2")),
    "sweep-linked-run": (["sweep", "--seeds", "1", "--out", "{inp}/linked_sweep"], {},
                         ("{inp}/linked_sweep", "runs/base__seed=1", "(to {inp}/folder)", "symbolic link")),
    "sweep-linked-figures": (["sweep", "--seeds", "1", "--out", "{inp}/linked_figures"], {},
                             ("{inp}/linked_figures", "figures (to {inp}/folder)", "symbolic link")),
    "report-linked-sweep": (["report", "{inp}/linked_sweep"], {}, ("{inp}/linked_sweep", "symbolic link")),
    "report-file": (["report", "{inp}/binary.toml"], {}, ("{inp}/binary.toml", "file")),
    "report-missing": (["report", "{inp}/nosweep"], {}, ("{inp}/nosweep",)),
    "report-garbage-csv": (["report", "{inp}/garbage_sweep"], {}, ("{inp}/garbage_sweep/results.csv",)),
    "export-not-a-run-folder": (["export", "{inp}/folder", "--mcap"], {}, ("{inp}/folder", "not a run folder")),
    "export-nothing": (["export", "{inp}/run"], {}, ("nothing to export", "--mcap")),
    # tampered run folders (see TAMPERED): one line naming the file and the fault, nothing written
    **{f"report-{k}": (["report", f"{{inp}}/tampered/{k}", "--html"], {}, (f"{{inp}}/tampered/{k}/{f}", *why))
       for k, (f, _, why) in TAMPERED.items() if f != "timeseries.npz"},
    **{f"export-{k}": (["export", f"{{inp}}/tampered/{k}", "--mcap"], {}, (f"{{inp}}/tampered/{k}/{f}", *why))
       for k, (f, _, why) in TAMPERED.items()},
    **{f"report-{k}": (["report", f"{{inp}}/replaced/{k}", "--html"], {}, (f"{{inp}}/replaced/{k}/{f}", why))
       for k, (f, why) in REPLACED.items() if f != "timeseries.npz"},
    **{f"export-{k}": (["export", f"{{inp}}/replaced/{k}", "--mcap"], {}, (f"{{inp}}/replaced/{k}/{f}", why))
       for k, (f, why) in REPLACED.items()},
    "watch-run-id": (["watch", "a/b"], {}, ("RUN_ID", "'a/b'")),
    "watch-refresh": (["watch", "r", "--refresh", "0"], {}, ("--refresh", "0.0")),
    "watch-idle": (["watch", "r", "--idle-timeout", "-1"], {}, ("--idle-timeout", "-1.0")),
    "watch-config": (["watch", "r", "--config", "{inp}/folder"], {}, ("--config", "{inp}/folder")),
    "radio-r0": (["radio", "--r0", "-1"], {}, ("--r0", "-1")),
    "radio-zeta": (["radio", "--zeta", "2"], {}, ("--zeta", "2")),
    "radio-text": (["radio", "--nu-s", "four"], {}, ("--nu-s", "four")),
    # environment variables
    "env-run-id-slash": (_run("sim.transport=zenoh"), {"COSIM_RUN_ID": "a/b"}, ("COSIM_RUN_ID", "'a/b'")),
    "env-run-id-long": (_run("sim.transport=zenoh"), {"COSIM_RUN_ID": LONG_ID}, ("COSIM_RUN_ID", LONG_ID)),
    "env-zenoh-config-missing": (_run("sim.transport=zenoh"), {"COSIM_ZENOH_CONFIG": "{inp}/missing.json5"},
                                 ("COSIM_ZENOH_CONFIG", "{inp}/missing.json5")),
    "env-zenoh-config-folder": (_run("sim.transport=zenoh"), {"COSIM_ZENOH_CONFIG": "{inp}/folder"},
                                ("COSIM_ZENOH_CONFIG", "{inp}/folder")),
    "env-zenoh-config-broken": (_run("sim.transport=zenoh"), {"COSIM_ZENOH_CONFIG": "{inp}/broken.json5"},
                                ("COSIM_ZENOH_CONFIG", "{inp}/broken.json5")),
    "env-memory-limit-text": (_run(), {"COSIM_MEMORY_LIMIT_GB": "lots"}, ("COSIM_MEMORY_LIMIT_GB", "lots")),
    "env-memory-limit-negative": (_run(), {"COSIM_MEMORY_LIMIT_GB": "-1"}, ("COSIM_MEMORY_LIMIT_GB", "-1")),
    "env-memory-limit-small": (_run(), {"COSIM_MEMORY_LIMIT_GB": "0.01"}, ("COSIM_MEMORY_LIMIT_GB", "10.2 MiB")),
}


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The input files the cases name (``{inp}``)."""
    d = tmp_path_factory.mktemp("inputs")
    (d / "binary.toml").write_bytes(bytes(range(256)) * 4)
    (d / "folder").mkdir()
    (d / "broken.toml").write_text("[sim\nduration = 1\n")
    (d / "section.toml").write_text("sim = 3\n")
    (d / "toplevel.toml").write_text('colour = "blue"\n')
    (d / "faults_scalar.toml").write_text("faults = 3\n")
    (d / "fault_kind.toml").write_text('[[faults]]\nkind = "meteor"\n')
    (d / "fault_agent.toml").write_text('[[faults]]\nkind = "crash"\nagent = 99\n')
    (d / "crash.toml").write_text('[[faults]]\nkind = "crash"\nagent = 3\nstart = 0.1\nrestart = 0.105\n')
    (d / "crash_twice.toml").write_text('[[faults]]\nkind = "crash"\nagent = 3\nstart = 0.1\n'
                                        '[[faults]]\nkind = "crash"\nagent = 3\nstart = 0.2\n')
    (d / "sweep_bad.toml").write_text("[sweep.grid]\n\"radio.extra_loss\" = [0.1, 2]\n")
    (d / "nomarkers.md").write_text("# a README without the key table's markers\n")
    (d / "huge_duration.toml").write_text("[sim]\nduration = 1e308\n")
    (d / "broken.json5").write_text("{ mode: ")
    (d / "garbage_sweep").mkdir()
    (d / "garbage_sweep" / "results.csv").write_bytes(b"\xff\xfe\x00garbage")
    for name, link in (("linked_sweep", "runs/base__seed=1__0123456789"), ("linked_figures", "figures")):
        (d / name / link).parent.mkdir(parents=True, exist_ok=True)
        (d / name / "sweep.json").write_text("{}\n")
        (d / name / link).symlink_to(d / "folder", target_is_directory=True)
    real = d / "run"
    assert main(["run", "--set", "sim.duration=0.05", "--quiet", "--no-figures", "--out", str(real)]) == 0
    for name, (file, tamper, _) in TAMPERED.items():
        shutil.copytree(real, d / "tampered" / name)
        (d / "tampered" / name / file).write_bytes(tamper((real / file).read_bytes()))
    for name, (file, _) in REPLACED.items():
        folder = d / "replaced" / name
        shutil.copytree(real, folder)
        (folder / file).unlink()
        if name.endswith("-link"):
            outside = d / "outside" / name / file
            outside.parent.mkdir(parents=True)
            shutil.copyfile(real / file, outside)
            (folder / file).symlink_to(outside)
        else:
            os.mkfifo(folder / file)
    return d


def _fill(text: str, inp: Path, out: Path) -> str:
    return text.replace("{inp}", str(inp)).replace("{out}", str(out))


def _one_line(err: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1, f"want one line on stderr, got {len(lines)}:\n{err}"
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("name", sorted(CONFIG))
def test_bad_input_is_one_line_and_exit_2(name: str, inputs: Path, tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    argv, env, needles = CONFIG[name]
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    for k, v in env.items():
        monkeypatch.setenv(k, _fill(v, inputs, cwd / "out"))
    code = main([_fill(a, inputs, cwd / "out") for a in argv])
    err = capsys.readouterr().err
    assert code == 2, err
    line = _one_line(err)
    assert line.startswith(f"cosim {argv[0]}: ") or line.startswith("cosim: "), line
    for needle in needles:
        assert _fill(needle, inputs, cwd / "out") in line, (needle, line)
    assert not any(cwd.iterdir()), sorted(p.name for p in cwd.iterdir())  # no output folder, nothing written
    folder = Path(_fill(argv[1], inputs, cwd / "out")) if argv[0] in ("report", "export") else None
    if folder is not None and folder.is_dir():  # nor into the folder read
        assert not {"report.html", "run.mcap"} & set(os.listdir(folder))


def test_enough_cases() -> None:
    assert len(CONFIG) >= 60
    commands = {argv[0] for argv, _, _ in CONFIG.values()}
    assert {"run", "config", "deploy", "coordinator", "agent", "sweep", "report", "watch", "radio"} <= commands


#: what only a subprocess shows: stderr not a terminal and 40 columns (rich used to
#: hard-wrap a long message there), the exit code of the interpreter
SUBPROCESS: dict[str, Case] = {
    "seed-huge": (_run("run.seed=99999999999999999999"), {}, ("run.seed", "99999999999999999999")),
    "lookahead-long-message": (["deploy", "--lookahead-ms", "5", "--out", "{out}"], {}, ("--lookahead-ms", "causality")),
    "memory-long-message": (_run("scenario.name=grid", "scenario.n=100000"), {}, ("scenario.n", "100000")),
    "agent-run-id": (["agent", "--agents", "0", "--run-id", "a/b"], {}, ("--run-id", "'a/b'")),
    "env-zenoh-config": (_run("sim.transport=zenoh"), {"COSIM_ZENOH_CONFIG": "{inp}/missing.json5"},
                         ("COSIM_ZENOH_CONFIG", "{inp}/missing.json5")),
}


@pytest.mark.parametrize("name", sorted(SUBPROCESS))
def test_bad_input_in_a_subprocess(name: str, inputs: Path, tmp_path: Path) -> None:
    argv, env, needles = SUBPROCESS[name]
    env_all = {**os.environ, "COLUMNS": "40", "PYTHONPATH": str(ROOT)}
    env_all.update({k: _fill(v, inputs, tmp_path / "out") for k, v in env.items()})
    p = subprocess.run([sys.executable, "-m", "cosim", *(_fill(a, inputs, tmp_path / "out") for a in argv)],
                       cwd=tmp_path, env=env_all, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    line = _one_line(p.stderr)
    assert len(line) > 40  # long enough that a wrap at 40 columns would have shown
    for needle in needles:
        assert _fill(needle, inputs, tmp_path / "out") in line, (needle, line)
    assert not any(tmp_path.iterdir())


#: (file table as TOML, --set overrides, the warning's text)
WARNINGS: dict[str, tuple[str, list[str], str]] = {
    "fault-after-end": ('[[faults]]\nkind = "blackout"\nagent = 1\nstart = 40.0\nend = 50.0\n', [],
                        "faults[0] (blackout) starts at 40.0 s, at or after the end of the run"),
    "fault-after-end-no-end": ('[[faults]]\nkind = "corrupt"\nfraction = 0.5\nstart = 40.0\n', [],
                               "faults[0] (corrupt) starts at 40.0 s"),
    "spoof-itself": ('[[faults]]\nkind = "spoof"\nagent = 4\nas_agent = 4\n', [], "agent 4 spoofs itself"),
    "outside-arena": ("", ["scenario.name=custom", "scenario.positions=[[0, 0], [60, 0], [200, 30]]",
                           "defence.arena_m=150"], "outside defence.arena_m = 150.0 m (agent 2 at [200, 30]"),
    "r-min-above-r-x": ("", ["channel.r_min=200"], "channel.r_min = 200.0 m >= channel.r_x = 150.0 m"),
}


@pytest.mark.parametrize("name", sorted(WARNINGS))
def test_warning_is_printed_once_and_the_run_goes_on(name: str, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    text, sets, want = WARNINGS[name]
    f = tmp_path / "c.toml"
    f.write_text(text)
    out = tmp_path / "out"
    argv = ["run", str(f), "--out", str(out), "--quiet", "--no-figures", "--set", "sim.duration=0.05"]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 0
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("cosim run: warning:") and want in line, line
    s: dict[str, Any] = json.loads((out / "summary.json").read_text())
    assert s["complete"] is True and s["sim_time_s"] == pytest.approx(0.05)


def test_a_sweep_prints_a_warning_once_for_all_its_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["sweep", "--grid", "sim.duration=0.05,0.1", "--seeds", "2", "--set", "channel.r_min=200",
                 "--out", str(tmp_path / "s"), "--dry-run", "--quiet"])
    assert code == 0
    captured = capsys.readouterr()
    assert captured.err.count("channel.r_min = 200.0 m >= channel.r_x") == 1
    assert captured.out.count("todo") == 4  # the plan goes on: four runs


def test_a_large_run_is_announced(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "--set", "sim.dt=1e-9"]) == 0  # 3e10 ticks: about half a year
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("cosim config: note: a large run:") and "3e+10 ticks" in line and "days" in line
    assert main(["config"]) == 0  # the paper's run is not
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("command", ["run", "deploy"])
def test_a_busy_live_port_is_one_line_and_exit_2(command: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """The live view starts once the folder is claimed (after the kernels load): a port
    taken by another program still leaves nothing behind (a deployment's --secret-out file
    neither), and starts no process."""
    import socket

    pytest.importorskip("foxglove")
    monkeypatch.chdir(tmp_path)
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        secret = ["--secret-out", str(tmp_path / "secret")] if command == "deploy" else []
        code = main([command, "--live", "--live-port", str(port), "--set", "sim.duration=0.05", "--quiet",
                     "--no-figures", "--out", str(tmp_path / "out"), *secret])
    line = _one_line(capsys.readouterr().err)
    assert code == 2, line
    assert line.startswith(f"cosim {command}: --live-port {port}: cannot serve the live view on it"), line
    assert not any(tmp_path.iterdir())


SIGINT_AT_IMPORT = """
import os, signal, sys

# Python's own SIGINT handler, as in a terminal: a parent that ignores SIGINT (a shell's
# background job) would otherwise pass the ignoring on, and the signal would do nothing
signal.signal(signal.SIGINT, signal.default_int_handler)


class _SigintAtNumpy:
    '''Sends SIGINT to this process as numpy is first imported (by cosim's imports).'''
    def find_spec(self, name, path=None, target=None):
        if name == "numpy":
            sys.meta_path.remove(self)
            os.kill(os.getpid(), signal.SIGINT)
        return None

sys.meta_path.insert(0, _SigintAtNumpy())
"""


def test_ctrl_c_while_cosim_imports_is_one_line_and_exit_130(tmp_path: Path) -> None:
    """A sitecustomize sends SIGINT while ``python -m cosim`` imports its modules: the
    interrupt lands there on every machine, however fast."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(SIGINT_AT_IMPORT)
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT)])}
    p = subprocess.run([sys.executable, "-m", "cosim", "run", "--out", "X"], cwd=cwd, env=env,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 130, p.stderr
    assert _one_line(p.stderr) == "cosim: interrupted (SIGINT)"
    assert not any(cwd.iterdir())
