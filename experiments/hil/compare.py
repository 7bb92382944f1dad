"""The team with agent 9 external (the reference agent, agent.py) against the same team
with agent 9 simulated: do their figures agree within the spread over seeds?

    python experiments/hil/compare.py                  # 5 seeds, 15 s each (about 4 min)
    python experiments/hil/compare.py --seeds 3 --duration 10

Both in the paper's scenario with ``radio.preset = "wifi-adhoc"`` (10 ms windows).
External: ``cosim deploy -P 3 --realtime`` (agent 9 alone in its process) beside
``agent.py``; simulated: the same configuration without ``scenario.external``, in one
process (in virtual time: a deployment gives the same results bit for bit). Figures: the
summary's median spacing error over the tail, final hull area, smallest algebraic
connectivity, and links born and died, counted from the time series for agents 0 to 8
(the external agent's own links are not recorded) plus agent 9's (from agent.py's
report when external). A figure agrees when the difference of the means is within twice
its standard error over the seeds (Welch); the table says so figure by figure.
Prints a Markdown table, and writes it to ``experiments/hil/results.md`` with the
command, the load average before and after (``os.getloadavg``) and each external run's
real-time figures (the machine's load is part of the result: the external agent and the
processes run on the wall clock).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from cosim import config
from cosim.deploy.launch import Deployment
from cosim.net import auth, zsession
from cosim.sim.kernel import Simulation

HERE = Path(__file__).resolve().parent
EXT = 9
FIGURES = ("spacing_error_median_tail", "hull_area_final", "lambda2_min", "links_born_0_8", "links_died_0_8",
           "links_born_9", "links_died_9")


def link_changes(ts: dict[str, Any], who: set[int]) -> tuple[int, int]:
    """Links born and died among the rows of agents ``who`` in a time series (sample to sample)."""
    born = died = 0
    prev: set[tuple[int, int]] = set()
    for k in range(int(ts["t"].size)):
        m = ts["link_sample"] == k
        now = {(i, j) for i, j in zip(ts["link_i"][m].tolist(), ts["link_j"][m].tolist(), strict=True) if i in who}
        born, died = born + len(now - prev), died + len(prev - now)
        prev = now
    return born, died


def figures(summary: dict[str, Any], ts: dict[str, Any]) -> dict[str, float]:
    out = {k: float(summary[k]) for k in FIGURES[:3]}
    out["links_born_0_8"], out["links_died_0_8"] = link_changes(ts, set(range(EXT)))
    out["links_born_9"], out["links_died_9"] = link_changes(ts, {EXT})
    return out


def external_run(cfg: dict[str, Any], tmp: Path, seed: int, duration: float, notes: list[str]
                 ) -> dict[str, float]:
    secret = auth.new_secret()
    path = auth.write_secret_file(tmp / f"s{seed}.secret", secret)
    port, run_id = zsession.free_port(), f"hil-compare-{seed}-{os.getpid()}"
    log = (tmp / f"agent-{seed}.jsonl").open("wb")  # a file, not a pipe nobody reads while it runs
    script = subprocess.Popen(
        [sys.executable, str(HERE / "agent.py"), "--run-id", run_id, "--id", str(EXT), "--x0", "188", "0",
         "--connect", zsession.loopback(port), "--secret-file", str(path), "--duration", str(duration + 2),
         "--report-s", "0.1"], stdout=log, stderr=subprocess.DEVNULL)
    try:
        with Deployment(cfg, 3, log_dir=tmp / f"logs-{seed}", run_id=run_id, realtime=1.0, secret=secret,
                        port=port) as d:
            res = d.run()
    finally:
        script.kill()
        script.wait(timeout=30)
        log.close()
    f = figures(res.summary, res.timeseries)
    reports = [json.loads(line) for line in (tmp / f"agent-{seed}.jsonl").read_text().splitlines() if line.strip()]
    ran = [r for r in reports if r["synced"] and r["t"] <= duration]
    f["links_born_9"], f["links_died_9"] = ran[-1]["born"], ran[-1]["died"]  # its own view (not recorded)
    rt = res.summary.get("realtime", {})
    notes.append(f"seed {seed}: missed {rt.get('missed_ticks')} of {rt.get('ticks')} ticks, max lag "
                 f"{rt.get('max_lag_s', 0):.3f} s, agent 9: {res.summary['deploy']['external'][str(EXT)]}")
    print(notes[-1], file=sys.stderr)
    return f


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--duration", type=float, default=15.0)
    a = p.parse_args()
    sets = [f"sim.duration={a.duration}", 'radio.preset="wifi-adhoc"']
    rows: dict[str, list[dict[str, float]]] = {"external": [], "simulated": []}
    notes: list[str] = []
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as d:
        for seed in range(1, a.seeds + 1):
            base = config.resolve({}, [*sets, f"run.seed={seed}"])
            sim = Simulation(base).run()
            rows["simulated"].append(figures(sim.summary, sim.timeseries))
            ext = config.resolve({}, [*sets, f"run.seed={seed}", f"scenario.external=[{EXT}]"])
            rows["external"].append(external_run(ext, Path(d), seed, a.duration, notes))
    table = ["| figure | simulated (mean ± sd) | external (mean ± sd) | difference | 2 SE | agree |",
             "| --- | --- | --- | --- | --- | --- |"]
    for k in FIGURES:
        s, e = (np.array([r[k] for r in rows[c]]) for c in ("simulated", "external"))
        diff = float(e.mean() - s.mean())
        se = math.sqrt(s.var(ddof=1) / s.size + e.var(ddof=1) / e.size) if s.size > 1 else math.nan
        ok = abs(diff) <= 2 * se
        table.append(f"| {k} | {s.mean():.4g} ± {s.std(ddof=1):.3g} | {e.mean():.4g} ± {e.std(ddof=1):.3g} | "
                     f"{diff:+.3g} | {2 * se:.3g} | {'yes' if ok else 'no'} |")
    load1 = os.getloadavg()
    print("\n".join(table))
    (HERE / "results.md").write_text(
        f"# experiments/hil/compare.py\n\n`python experiments/hil/compare.py --seeds {a.seeds} --duration "
        f"{a.duration:g}` (sets: {', '.join(sets)}), load average {load0[0]:.2f} before, {load1[0]:.2f} after, "
        f"on {os.cpu_count()} cores.\n\n" + "\n".join(table) + "\n\nThe external runs:\n\n"
        + "".join(f"* {n}\n" for n in notes))
    return 0


if __name__ == "__main__":
    sys.exit(main())
