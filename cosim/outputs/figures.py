"""Figures of a run, drawn from its time series alone (so they can be redrawn). A run in
space (positions (T, n, 3)) has its formation seen from above and one figure more,
``space.png``: the trajectories in space and seen from the side."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.outputs.io import save_figure

#: the report's caption of each figure of a run (``report.html``)
CAPTIONS = {
    "formation": "Formation: each agent's trajectory, the links at the start and at the end (Fig. 4)",
    "estimates": "Each link's estimate r̂ of the optimal spacing r* against time (Fig. 5)",
    "outage": "Estimated against true outage, every link and sample",
    "space": "A team in space: the trajectories and the links at the end, in 3-D and seen from the side",
}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _links_at(ts: dict[str, npt.NDArray[Any]], k: int) -> set[tuple[int, int]]:
    m = ts["link_sample"] == k
    return {(min(a, b), max(a, b)) for a, b in zip(ts["link_i"][m].tolist(), ts["link_j"][m].tolist(), strict=True)}


def formation(ts: dict[str, npt.NDArray[Any]], path: Path) -> None:
    """Trajectories, with the links at the start (first sample with links) and the end (Fig. 4);
    a team in space seen from above."""
    plt = _plt()
    pos = ts["positions"][..., :2]
    fig, ax = plt.subplots(figsize=(6.4, 5.4), layout="constrained")
    for i in range(pos.shape[1]):
        ax.plot(pos[:, i, 0], pos[:, i, 1], color="0.6", lw=0.8, label="trajectories" if i == 0 else None)
    with_links = np.unique(ts["link_sample"])
    first = int(with_links[0]) if with_links.size else 0
    last = len(ts["t"]) - 1
    for k, style, label in ((first, dict(color="tab:orange", ls="--", lw=0.8), "start"),
                            (last, dict(color="tab:blue", lw=1.2), "end")):
        for n, (a, b) in enumerate(sorted(_links_at(ts, k))):
            ax.plot(*pos[k, [a, b]].T, **style, label=f"links at {label} (t = {ts['t'][k]:.2f} s)" if n == 0 else None)
    ax.scatter(pos[0, :, 0], pos[0, :, 1], marker="o", facecolor="none", edgecolor="k", label="start")
    ax.scatter(pos[last, :, 0], pos[last, :, 1], marker="o", color="k", label="end")
    for i in range(pos.shape[1]):
        ax.annotate(str(i + 1), pos[last, i], textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Formation and links" if ts["positions"].shape[2] == 2 else "Formation and links, from above")
    fig.legend(loc="outside lower center", ncol=3, fontsize=9, frameon=False)  # below the map: it hides no agent
    save_figure(fig, path)
    plt.close(fig)


def space(ts: dict[str, npt.NDArray[Any]], path: Path) -> None:
    """A team in space: trajectories and the links at the end in 3-D (mplot3d), and seen from
    the side (x against altitude z)."""
    plt = _plt()
    pos = ts["positions"]
    last = len(ts["t"]) - 1
    fig = plt.figure(figsize=(11.0, 5.0), layout="constrained")
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    side = fig.add_subplot(1, 2, 2)
    links = sorted(_links_at(ts, last))
    for i in range(pos.shape[1]):
        ax3.plot(pos[:, i, 0], pos[:, i, 1], pos[:, i, 2], color="0.6", lw=0.8)
        side.plot(pos[:, i, 0], pos[:, i, 2], color="0.6", lw=0.8, label="trajectories" if i == 0 else None)
    for n, (a, b) in enumerate(links):
        ax3.plot(*pos[last, [a, b]].T, color="tab:blue", lw=1.2)
        side.plot(pos[last, [a, b], 0], pos[last, [a, b], 2], color="tab:blue", lw=1.2,
                  label=f"links at the end (t = {ts['t'][last]:.2f} s)" if n == 0 else None)
    for ax, cols in ((ax3, (0, 1, 2)), (side, (0, 2))):
        ax.scatter(*(pos[0, :, c] for c in cols), marker="o", facecolor="none", edgecolor="k", label="start")
        ax.scatter(*(pos[last, :, c] for c in cols), marker="o", color="k", label="end")
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("altitude z (m)")
    ax3.set_title("In space")
    side.axhline(0.0, color="tab:brown", lw=1, label="ground")
    side.set_aspect("equal", adjustable="datalim")
    side.set_xlabel("x (m)")
    side.set_ylabel("altitude z (m)")
    side.set_title("From the side")
    side.legend(fontsize=8, loc="best")
    save_figure(fig, path)
    plt.close(fig)


def estimates(ts: dict[str, npt.NDArray[Any]], r_star: float, path: Path) -> None:
    """r_hat of every link against time, with r* (Fig. 5); where the seeker runs on a sparser
    graph than the law's (``neighbours.seek``), of the links while sought (a gap: not sought)."""
    from cosim.sim.metrics import links_sought

    plt = _plt()
    t = ts["t"]
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    keys = ts["link_i"] * (ts["positions"].shape[1] + 1) + ts["link_j"]
    r_hat = np.where(links_sought(ts), ts["r_hat"], np.nan)
    for key in np.unique(keys):
        m = keys == key
        ax.plot(t[ts["link_sample"][m]], r_hat[m], lw=0.6)
    ax.axhline(r_star, color="k", ls="--", lw=1, label=f"r* = {r_star:.2f} m")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("r_hat (m)")
    ax.set_title("Estimates of r* on every link" if "link_sought" not in ts else
                 "Estimates of r* on the links sought (neighbours.seek)")
    ax.legend()
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def outage(ts: dict[str, npt.NDArray[Any]], path: Path) -> None:
    """Estimated against true outage, every link and sample."""
    plt = _plt()
    est, true = ts["outage_est"], ts["outage_true"]
    ok = np.isfinite(est) & np.isfinite(true)
    fig, ax = plt.subplots(figsize=(5.0, 5.0))
    ax.scatter(true[ok], est[ok], s=2, alpha=0.3)
    ax.plot([0, 1], [0, 1], color="k", lw=1, ls="--")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_xlabel("true outage P_out(r)")
    ax.set_ylabel("estimated outage")
    ax.set_title("Outage estimates per link")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def draw_all(ts: dict[str, npt.NDArray[Any]], r_star: float, folder: Path) -> list[Path]:
    """Draw formation.png, estimates.png and outage.png (and, for a team in space, space.png)
    into ``folder``; return their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    formation(ts, folder / "formation.png")
    estimates(ts, r_star, folder / "estimates.png")
    outage(ts, folder / "outage.png")
    out = [folder / "formation.png", folder / "estimates.png", folder / "outage.png"]
    if ts["positions"].shape[2] == 3:
        space(ts, folder / "space.png")
        out.append(folder / "space.png")
    return out
