"""The README's pictures of the viewable outputs, remade from a run:

* ``formation_frame.png``: a frame of ``figures/formation.gif`` (``cosim run --animate``);
* ``report.png``: headless Chromium's screenshot of ``report.html`` (``cosim report RUN --html``).

The run is the paper's scenario for ``--duration`` s (default 10) with agent 9 crashing at
4 s and restarting at 6 s (so the report has fault events).

    python experiments/viz/make_images.py            # needs the viz extra and chromium
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image

HERE = Path(__file__).parent
CONFIG = """
[[faults]]
kind = "crash"
agent = 9
start = 4.0
restart = 6.0
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated seconds")
    ap.add_argument("--frame", type=float, default=0.5, help="which frame, as a fraction of the run")
    a = ap.parse_args()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("needs chromium (Debian: apt-get install chromium)")
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        (t / "crash.toml").write_text(CONFIG)
        run = t / "paper-crash"
        cosim = [sys.executable, "-m", "cosim"]
        subprocess.run([*cosim, "run", str(t / "crash.toml"), "--set", f"sim.duration={a.duration}", "--quiet",
                        "--animate", "--out", str(run)], check=True)
        subprocess.run([*cosim, "report", str(run), "--html"], check=True)
        with Image.open(run / "figures" / "formation.gif") as im:
            im.seek(round(a.frame * (im.n_frames - 1)))
            im.convert("RGB").quantize(64).save(HERE / "formation_frame.png", optimize=True)
        shot = t / "report.png"
        subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                        "--disable-component-update", "--disable-sync", "--no-first-run",
                        f"--user-data-dir={t / 'profile'}", f"--screenshot={shot}", "--window-size=1280,1000",
                        (run / "report.html").resolve().as_uri()], check=True, capture_output=True)
        with Image.open(shot) as im:
            im.convert("RGB").resize((960, 750), Image.Resampling.LANCZOS).quantize(128).save(
                HERE / "report.png", optimize=True)
    for p in ("formation_frame.png", "report.png"):
        print(HERE / p, (HERE / p).stat().st_size, "bytes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
