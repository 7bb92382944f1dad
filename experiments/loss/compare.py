"""Independent loss and Gilbert-Elliott bursts against the same average extra loss.

Reads the three sweeps' results.csv (independent.toml, burst10.toml, burst100.toml),
puts every run on one axis, the average extra loss L (``radio.extra_loss``, or
``p_gb / (p_gb + p_bg)`` for the bursts), and draws each measure against L with
95 % Student-t bands, one line per loss model. Writes ``compare.csv`` (mean,
half-width, n per model and level) and ``figures/`` under ``--out``.

    python experiments/loss/compare.py [--out experiments/loss/out]
"""

from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path

from cosim import sweep
from cosim.outputs.io import save_figure, write_text

MODELS = {  # sweep folder -> (label, p_bg of the bursts or None)
    "independent": ("independent", None),
    "burst10": ("bursts of 10 packets (10 ms)", 0.1),
    "burst100": ("bursts of 100 packets (0.1 s)", 0.01),
}
MEASURES = ["convergence_time_s", "estimate_error_median", "estimate_error_max", "connected_throughout",
            "lambda2_min", "links_died", "spacing_median", "packets.loss_ratio"]


def level(row: dict[str, str], p_bg: float | None) -> float:
    """The run's average extra loss."""
    if p_bg is None:
        return round(float(row["radio.extra_loss"]), 6)
    p_gb = float(row["radio.burst_p_gb"])
    return round(p_gb / (p_gb + p_bg), 6)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).parent / "out"), help="folder of the three sweeps")
    args = ap.parse_args()
    out = Path(args.out)
    table: list[dict[str, object]] = []
    for folder, (label, p_bg) in MODELS.items():
        res = sweep.read_results(out / folder / "results.csv")
        groups: dict[float, list[dict[str, str]]] = {}
        for r in res.rows:
            if r["status"] == "ok":
                groups.setdefault(level(r, p_bg), []).append(r)
        if p_bg is not None:  # the bursts' L = 0 is the independent sweep's 0
            zero = sweep.read_results(out / "independent" / "results.csv").rows
            groups[0.0] = [r for r in zero if r["status"] == "ok" and float(r["radio.extra_loss"]) == 0.0]
        for lv in sorted(groups):
            row: dict[str, object] = {"model": label, "loss": lv, "runs": len(groups[lv])}
            for m in MEASURES:
                vals = [v for v in (sweep._num(r.get(m)) for r in groups[lv]) if v is not None]
                mean, half = sweep.t_ci95(vals) if vals else (None, None)
                row[f"{m}.mean"], row[f"{m}.ci95"], row[f"{m}.n"] = mean, half, len(vals)
            table.append(row)
    cols = ["model", "loss", "runs"] + [f"{m}.{s}" for m in MEASURES for s in ("mean", "ci95", "n")]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for row in table:
        w.writerow(["" if row.get(c) is None else row.get(c) for c in cols])
    write_text(out / "compare.csv", buf.getvalue())

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for m in MEASURES:
        fig, ax = plt.subplots(figsize=(6.0, 4.0))
        for _, (label, _) in MODELS.items():
            pts = [r for r in table if r["model"] == label and r[f"{m}.mean"] is not None]
            x = [float(str(r["loss"])) for r in pts]
            y = [float(str(r[f"{m}.mean"])) for r in pts]
            h = [float(str(r[f"{m}.ci95"])) if r[f"{m}.ci95"] is not None else 0.0 for r in pts]
            (ln,) = ax.plot(x, y, marker="o", label=label)
            ax.fill_between(x, [a - b for a, b in zip(y, h, strict=True)],
                            [a + b for a, b in zip(y, h, strict=True)], color=ln.get_color(), alpha=0.2, lw=0)
        ax.set_xlabel("average extra loss")
        ax.set_ylabel(m)
        ax.set_title(f"{m} (mean, 95 % CI over 5 seeds)", fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        save_figure(fig, out / "figures" / f"{m}.png", dpi=100)
        plt.close(fig)
    print(f"wrote {out / 'compare.csv'} and {len(MEASURES)} figures in {out / 'figures'}")


if __name__ == "__main__":
    main()
