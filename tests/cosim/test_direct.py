"""The direct integration (``cosim.sim.direct``) on its edge list gives the same bits as
the paper's simulation written plainly on n x n matrices (:func:`reference`, the form
direct.py had before issue 26): every sample's positions, estimates and links, through
link births and deaths, r_hat's bounds, both J sources, the fixed rule and, beyond
``ALL_PAIRS`` agents, the Verlet list found again as the agents move."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from cosim import config
from cosim.config import build
from cosim.model import control
from cosim.sim import direct
from radios import channel


def reference(cfg: dict) -> dict[str, np.ndarray]:
    """Eqs. (10) and (11) stepped on n x n matrices, every pair every step."""
    ap = build.agent(cfg)
    x = np.array(cfg["scenario"]["positions"], dtype=np.float64)
    n, e, dt = x.shape[0], ap.esc, ap.dt
    steps, every = build.ticks(cfg, cfg["sim"]["duration"]), config.sample_ticks(cfg)
    allowed = np.zeros((n, n), dtype=bool)
    for a, b in ap.nbr.links:
        allowed[a, b] = allowed[b, a] = True
    link, r_hat, xi, eta = np.zeros((n, n), dtype=bool), np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    out: dict[str, list[Any]] = {"t": [], "positions": [], "r_hat": [], "link": []}
    for k in range(steps + 1):
        t = k * dt
        diff = x[None, :, :] - x[:, None, :]
        r = np.sqrt((diff**2).sum(axis=2))
        new = (r <= ap.nbr.range) & ~np.eye(n, dtype=bool) if ap.nbr.rule == "range" else allowed.copy()
        d = e.a * math.sin(e.omega0 * t)
        born = new & ~link
        r_hat, xi = np.where(born, r, r_hat), np.where(born, 0.0, xi)
        j = channel.index(np.maximum(r_hat + d if ap.j_source == "model" else r, 1e-9), ap.channel)
        eta, link = np.where(born, j, eta), new
        if k % every == 0 or k == steps:
            for key, v in (("t", t), ("positions", x.copy()), ("r_hat", np.where(link, r_hat, np.nan)),
                           ("link", link.copy())):
                out[key].append(v)
        if k == steps:
            break
        w = np.where(link, 1.0 - (r_hat + d) / np.maximum(r, 1e-9), 0.0)
        u = np.asarray(control.gain(ap.control.mu, link.sum(axis=1)))[:, None] * np.einsum("ij,ijk->ik", w, diff)
        xi_n = xi + dt * e.omega_l * ((j - eta) * d - xi)
        eta = eta + dt * e.omega_h * (j - eta)
        r_n = r_hat + dt * e.k * xi
        lo, hi = r_n < e.rhat_min, r_n > e.rhat_max
        xi = np.where((lo & (xi_n < 0)) | (hi & (xi_n > 0)), 0.0, xi_n)
        r_hat = np.clip(r_n, e.rhat_min, e.rhat_max)
        x = x + dt * u
    return {key: np.array(v) for key, v in out.items()}


def _births_and_deaths(r: dict[str, np.ndarray]) -> bool:
    born = r["link"][1:] & ~r["link"][:-1]
    return bool(born.any() and (r["link"][:-1] & ~r["link"][1:]).any())


def _on_bounds(r: dict[str, np.ndarray]) -> bool:
    return bool(np.isin(r["r_hat"], (60.0, 70.0)).any())


CASES: dict[str, tuple[list[str], Any]] = {
    "paper, J from the model": (["sim.duration=3"], _births_and_deaths),
    "paper, J oracle": (["sim.duration=3", 'esc.j_source="oracle"'], None),
    "paper, range 70 m": (["sim.duration=2", "neighbours.range=70"], _births_and_deaths),
    "paper, r_hat on its bounds": (["sim.duration=2", "esc.rhat_min=60", "esc.rhat_max=70", "esc.k=400"],
                                   _on_bounds),
    "paper, r_hat_min below the dither: J's floor at every step": (["sim.duration=1", "esc.rhat_min=0.1"], None),
    "paper, fixed links": (["sim.duration=2", 'neighbours.rule="fixed"',
                            "neighbours.links=[[0,1],[1,2],[2,3],[3,4],[4,5],[5,6],[6,7],[7,8],[8,9],[4,9]]"], None),
    "grid of 40, Verlet list": (['scenario.name="grid"', "scenario.n=40", "sim.duration=1"], _births_and_deaths),
    "grid of 40, range 60 m: every link dies": (['scenario.name="grid"', "scenario.n=40", "sim.duration=1.5",
                                                 "neighbours.range=60"], lambda r: not r["link"][-1].any()),
}


@pytest.mark.parametrize(("sets", "witness"), CASES.values(), ids=CASES.keys())
def test_same_bits_as_the_n_by_n_form(sets: list[str], witness: Any) -> None:
    cfg = config.resolve({}, [*sets, "sim.sample_interval=0.01"])
    got, want = direct.integrate(cfg), reference(cfg)
    for key, v in want.items():
        assert np.array_equal(got[key], v, equal_nan=True), key
    assert witness is None or witness(want)  # the case shows what it is named for


def test_the_verlet_list_is_found_again_as_agents_move(monkeypatch: pytest.MonkeyPatch) -> None:
    """The grid of 40 runs on a Verlet list that is gathered again as it moves (else the
    case above would not test it)."""
    gathered = []
    gather = direct._Pairs._gather
    monkeypatch.setattr(direct._Pairs, "_gather", lambda self: (gathered.append(1), gather(self))[1])
    cfg = config.resolve({}, CASES["grid of 40, Verlet list"][0])
    assert len(cfg["scenario"]["positions"]) > direct.ALL_PAIRS
    direct.integrate(cfg)
    assert len(gathered) >= 2  # at the start, and again
