"""The kernel's and the csma medium's rows of issue 26's table, two trees side by side in
one sitting. Prints figures; not a test.

    python experiments/bench/bench_trees.py BEFORE_PYTHON AFTER_PYTHON [--rounds 3] [--only TEXT]

``BEFORE_PYTHON`` and ``AFTER_PYTHON``: the python of a virtual environment where each tree
is installed (``pip install -c constraints.txt -e TREE``). Each measure is a fresh
subprocess of that python, pinned to core 0: the CPU time of ``Simulation.run`` after a
warm-up run in the same process, the trees taking turns, the minimum of ``--rounds``, the
load average beside each figure. The configurations: the paper scenario (J from packets,
J from the model), the jittered grid of 10 and 1,000 agents (cost per delivered packet),
and the loads of ns-3's figures (``bench_mac.py``): a 5 m circle of n stations offered 4 kHz
each over csma, and the paper's layout over ``wifi-adhoc`` at 100 to 1000 Hz. The raw
figures go to ``--json FILE`` if given.
"""
import json
import subprocess
import sys
import tempfile

CHILD = r'''
import json, os, sys, time
os.sched_setaffinity(0, {0})
from cosim import config
from cosim.sim.kernel import Simulation
sets = json.loads(sys.argv[1]); dur = float(sys.argv[2])
Simulation(config.resolve({}, [*sets, f"sim.duration={min(dur, 0.02)}"])).run()
sim = Simulation(config.resolve({}, [*sets, f"sim.duration={dur}"]))
c0 = time.process_time(); r = sim.run(); c = time.process_time() - c0
print(json.dumps({"cpu": c, "rtf": dur / c, "delivered": r.summary["packets"]["delivered"],
                  "load": os.getloadavg()[0]}))
'''

def circle(n: int) -> list[str]:
    import math
    pos = [[5.0 * math.cos(2 * math.pi * k / n), 5.0 * math.sin(2 * math.pi * k / n)] for k in range(n)]
    return ['scenario.name="custom"', f"scenario.positions={json.dumps(pos)}", "sim.dt=0.00025",
            "radio.beacon_hz=4000", 'radio.mac.kind="csma"', 'esc.j_source="model"']


CASES = {
    "paper packets 10 s": (['esc.j_source="packets"'], 10.0),
    "paper model 10 s": (['esc.j_source="model"'], 10.0),
    "grid 10 packets 10 s": (['scenario.name="grid"', "scenario.n=10", 'esc.j_source="packets"',
                              "sim.sample_interval=0.05"], 10.0),
    "grid 1000 packets 0.1 s": (['scenario.name="grid"', "scenario.n=1000", 'esc.j_source="packets"',
                                 "sim.sample_interval=0.05"], 0.1),
    **{f"csma circle {n}": (circle(n), 1.0) for n in (2, 5, 10, 20)},
    **{f"wifi-adhoc paper {hz} Hz": (['radio.mac.preset="wifi-adhoc"', 'esc.j_source="packets"',
                                      f"radio.beacon_hz={hz}"], 1.0) for hz in (100, 250, 500, 1000)},
}


def run(py: str, sets: list[str], dur: float) -> dict:
    out = subprocess.run([py, "-c", CHILD, json.dumps(sets), str(dur)], capture_output=True, text=True,
                         cwd=tempfile.gettempdir(), timeout=3600)
    if out.returncode:
        return {"error": out.stderr.strip().splitlines()[-1][:200]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def _fmt(r: dict | None) -> str:
    if r is None:
        return "error"
    per = r["cpu"] / max(r["delivered"], 1) * 1e6
    return f"RTF {r['rtf']:.4g} (CPU {r['cpu']:.3f} s, {per:.3f} us/delivered, load {r['load']:.2f})"


def main() -> None:
    before, after = sys.argv[1], sys.argv[2]
    rounds = int(sys.argv[sys.argv.index("--rounds") + 1]) if "--rounds" in sys.argv else 3
    only = sys.argv[sys.argv.index("--only") + 1] if "--only" in sys.argv else ""
    res: dict[str, dict[str, list[dict]]] = {}
    for name, (sets, dur) in CASES.items():
        if only and only not in name:
            continue
        res[name] = {"before": [], "after": []}
        for _ in range(rounds):
            for tree, py in (("before", before), ("after", after)):
                res[name][tree].append(run(py, sets, dur))
        b = min((r for r in res[name]["before"] if "cpu" in r), key=lambda r: r["cpu"], default=None)
        a = min((r for r in res[name]["after"] if "cpu" in r), key=lambda r: r["cpu"], default=None)
        print(f"{name:28s} before {_fmt(b)} | after {_fmt(a)}", flush=True)
    if "--json" in sys.argv:
        with open(sys.argv[sys.argv.index("--json") + 1], "w") as f:
            json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
