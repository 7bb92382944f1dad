"""Summary measures on synthetic time series whose answers are known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.sim import metrics


def dithered(r_star: float = 68.0, a: float = 2.0, w: float = 10.0, seconds: float = 6.0):
    """Three agents on a line; link 0-1 lives throughout with spacing
    r_star + 1 + a cos(w (t - end)) and r_hat = r_star - 0.5; link 1-2 dies at 3 s."""
    t = np.arange(0.0, seconds + 1e-9, 0.01)
    sp = r_star + 1.0 + a * np.cos(w * (t - seconds))  # at its crest at the end
    pos = np.zeros((t.size, 3, 2))
    pos[:, 1, 0] = sp
    pos[:, 2, 0] = sp + 200.0
    rows = []
    for k, tk in enumerate(t):
        rows.append((k, 0, 1, r_star - 0.5, sp[k]))
        if tk < 3.0:
            rows.append((k, 1, 2, 30.0, 200.0))
    s_idx, li, lj, rh, spacing = (np.array(c) for c in zip(*rows, strict=True))
    nan = np.full(s_idx.size, np.nan)
    ts = {"t": t, "positions": pos, "link_sample": s_idx.astype(np.int64), "link_i": li.astype(np.int64),
          "link_j": lj.astype(np.int64), "r_hat": rh.astype(float), "spacing": spacing.astype(float),
          "outage_est": nan, "outage_true": nan}
    return ts, sp


def test_tail_means_remove_the_dither_and_ignore_dead_links() -> None:
    r_star, w = 68.0, 10.0
    tail = 3 * 2 * math.pi / w  # whole dither periods
    ts, sp = dithered(r_star, w=w)
    rh, spm = metrics.tail_means(ts, tail)
    assert rh.shape == (1,)  # the link that died is not judged
    np.testing.assert_allclose(rh, [r_star - 0.5])
    np.testing.assert_allclose(spm, [r_star + 1.0], atol=0.02)
    s = metrics.summarize(ts, r_star, settle_s=0.0, tail_s=tail)
    assert s["links_final"] == 1
    inst = abs(sp[-1] - r_star) / r_star
    assert abs(s["spacing_error_median"] - inst) < 1e-12
    assert abs(inst - 1.0 / r_star) > 0.01  # the instant carries the dither
    assert abs(s["spacing_error_median_tail"] - 1.0 / r_star) < 0.02 / r_star
    assert abs(s["estimate_error_median_tail"] - 0.5 / r_star) < 1e-12
    assert s["tail_s"] == tail


def test_outage_bias_and_rms_apart_per_link_and_pooled() -> None:
    """Link 0 -> 1 is off by +0.02 exactly, link 1 -> 0 by +-0.05 in turn (no bias):
    the pooled mean |e| (0.035) mixes the two; bias and RMS tell them apart."""
    k = 400
    e01 = np.full(k, 0.02)
    e10 = np.where(np.arange(k) % 2 == 0, 0.05, -0.05)
    ts = {"positions": np.zeros((k, 2, 2)), "link_i": np.r_[np.zeros(k), np.ones(k)].astype(np.int64),
          "link_j": np.r_[np.ones(k), np.zeros(k)].astype(np.int64),
          "outage_true": np.full(2 * k, 0.1), "outage_est": 0.1 + np.r_[e01, e10]}
    o = metrics.outage_errors(ts)
    assert math.isclose(o["outage_estimate_error"], 0.035)
    assert math.isclose(o["outage_estimate_bias"], 0.01, abs_tol=1e-12)
    assert math.isclose(o["outage_estimate_rms"], math.sqrt((0.02**2 + 0.05**2) / 2))
    assert math.isclose(o["outage_estimate_bias_link_median"], 0.01, abs_tol=1e-12)
    assert math.isclose(o["outage_estimate_bias_link_max"], 0.02)
    assert math.isclose(o["outage_estimate_rms_link_median"], (0.02 + 0.05) / 2)
    assert math.isclose(o["outage_estimate_rms_link_max"], 0.05)
    ts["outage_est"] = np.full(2 * k, np.nan)
    assert set(metrics.outage_errors(ts).values()) == {None}


def test_connectivity_is_judged_from_the_settle_time() -> None:
    """A graph with no link before 0.05 s and a chain after: connected from the settle time."""
    t = np.arange(0.0, 0.3, 0.01)
    rows = [(k, i, i + 1) for k, tk in enumerate(t) if tk >= 0.05 for i in range(2)]
    s_idx, li, lj = (np.array(c, dtype=np.int64) for c in zip(*rows, strict=True))
    ts = {"t": t, "positions": np.zeros((t.size, 3, 2)), "link_sample": s_idx, "link_i": li, "link_j": lj}
    assert metrics._connectivity(ts, 0.1, 300)["connected_throughout"] is True
    assert metrics._connectivity(ts, 0.004, 300)["connected_throughout"] is False


def test_lambda2_of_a_disconnected_graph_is_exactly_zero() -> None:
    """Two components: LAPACK's zero eigenvalue is rounding noise of either sign; the
    figure is 0.0 exactly, and a connected path keeps its value (2 - 2 cos(pi / n))."""
    i, j = np.array([0, 1, 3, 4, 6, 7]), np.array([1, 2, 4, 5, 7, 8])  # three paths of three
    assert metrics.lambda2(9, i, j) == 0.0
    i, j = np.arange(9), np.arange(1, 10)  # a path of ten
    assert metrics.lambda2(10, i, j) == pytest.approx(2 - 2 * np.cos(np.pi / 10), rel=1e-12)
