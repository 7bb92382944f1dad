"""Outage estimators from received packets: loss counting against the received-SNR
censored maximum likelihood, with time-based forgetting (radios/ESTIMATORS.md).

Every packet comes from the radio's own draws: independent Rayleigh fading from
``Radio.decide_pairs`` and ``Radio.received_snr_db``, correlated fading from the
radio's Gauss-Markov chain (:class:`radios.loss.FadingChain`, the same chain and
decision ``Radio`` uses). A link is a receiver at a fixed distance, chosen so that
the true outage is ``p`` (:func:`radios.channel.r_x_from_zeta`). Sections:

* ``iid``: bias, variance and variance gain over loss counting at equal sample count,
  for exact SNRs, 1 dB reports taken at face value (``naive``) and 1 dB reports as
  intervals (the estimator's choice); 95 % bootstrap intervals on the gain;
* ``asymptotic``: the bias of the quantised estimators for infinitely many samples
  (the expected sufficient statistics, solved exactly);
* ``forgetting``: bias and RMS error against f tau (samples per time constant);
* ``step``: time to 63 % of a step of P_out at 10, 100 and 1,000 Hz;
* ``fading``: RMS error under correlated fading (8 Hz Doppler) at 1 kHz and 100 Hz,
  with the prediction for the loss-counting kinds from the exact autocovariance of the
  loss indicator (effective sample count).

    python experiments/snr_estimator/measure.py [--section all] [--quick]
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import numpy.typing as npt
from scipy.special import gammainc

from radios import CorrelatedFading, Radio, RadioParams, SnrReport
from radios import kernels as E
from radios.channel import ChannelParams, r_x_from_zeta
from radios.estimators import EstimatorParams, snr_gain
from radios.loss import FadingChain

Array = npt.NDArray[np.float64]
CH = ChannelParams()
REPORT = SnrReport()  #: 1 dB steps, 0 to 70 dB
NAN = math.nan


def mean_snr_db(p: float, ch: ChannelParams = CH) -> float:
    """Mean SNR (dB) of the link whose outage is ``p``."""
    return 10.0 * math.log10((2.0**ch.delta - 1.0) / -math.log1p(-p))


def rayleigh_draws(distance: Array, links: int, seed: int,
                   params: RadioParams | None = None) -> tuple[npt.NDArray[np.bool_], Array]:
    """``links`` independent links (sender 0 to receivers 1..links), packet k of each at
    ``distance[k]`` (m): (received (links, n), received SNR in dB (links, n), unquantised,
    NaN where lost), from ``Radio.decide_pairs`` and ``Radio.received_snr_db`` of a
    radio of ``params`` (default: the default radio, independent Rayleigh fading)."""
    n = distance.size
    radio = Radio(params or RadioParams(channel=CH), seed, links + 1)
    rx = np.repeat(np.arange(1, links + 1, dtype=np.int64), n)
    seq = np.tile(np.arange(n, dtype=np.int64), links)
    snd = np.zeros_like(rx)
    d = np.tile(np.asarray(distance, dtype=np.float64), links)
    ok = radio.decide_pairs(snd, seq, np.zeros(rx.size), rx, d).delivered
    snr = radio.received_snr_db(snd, seq, rx, d)
    return ok.reshape(links, n), np.where(ok, snr, NAN).reshape(links, n)


def stationary_draws(p: float, links: int, n: int, seed: int,
                     params: RadioParams | None = None) -> tuple[npt.NDArray[np.bool_], Array]:
    """:func:`rayleigh_draws` at the fixed distance of fading outage ``p``."""
    return rayleigh_draws(np.full(n, r_x_from_zeta(p, CH)), links, seed, params)


def fading_draws(p: float, links: int, n: int, interval: float, seed: int, doppler: float = 8.0,
                 every: int = 1) -> tuple[npt.NDArray[np.bool_], Array]:
    """Correlated fading: the radio's Gauss-Markov chain of ``CorrelatedFading(doppler,
    interval)`` on ``links`` links at the distance of outage ``p``; every ``every``-th
    of ``n * every`` packets is kept (a slower sender on the same physical channel).
    Lost iff |h|^2 < -ln(1 - p), as ``Radio`` decides; SNR = SNR(r) |h|^2 (dB)."""
    chain = FadingChain(links + 1, seed, CorrelatedFading(doppler, interval, model="gauss-markov"))
    rx = np.arange(1, links + 1, dtype=np.int64)
    thr = -math.log1p(-p)
    ok = np.empty((links, n), dtype=bool)
    snr = np.empty((links, n))
    mean_db = mean_snr_db(p)
    for k in range(n * every):
        h2 = np.abs(chain.state_at(0, rx, k)) ** 2
        if k % every == 0:
            j = k // every
            ok[:, j] = h2 >= thr
            snr[:, j] = np.where(ok[:, j], mean_db + 10.0 * np.log10(h2), NAN)
    return ok, snr


def run_estimator(ep: EstimatorParams, ok: npt.NDArray[np.bool_], snr_db: Array | None,
                  t: Array) -> Array:
    """(links, n): the estimate after each packet of each link (one estimator per link)."""
    out = np.empty(ok.shape)
    for li in range(ok.shape[0]):
        out[li] = ep.make().run(ok[li].astype(np.float64), t, None if snr_db is None else snr_db[li])
    return out


def bootstrap_ratio(a: Array, b: Array, reps: int = 400, seed: int = 0) -> tuple[float, float]:
    """95 % bootstrap interval of var(a) / var(b) over paired batches."""
    g = np.random.default_rng(seed)
    idx = g.integers(0, a.size, (reps, a.size))
    r = a[idx].var(axis=1) / b[idx].var(axis=1)
    lo, hi = np.quantile(r, [0.025, 0.975])
    return float(lo), float(hi)


# ---------------------------------------------------------------- iid


def iid_section(quick: bool) -> None:
    batches, n = (500, 200) if quick else (2000, 200)
    print(f"## iid: {batches} batches of {n} packets per P_out, tau = inf (batch estimates)\n")
    print("| P_out | counting: bias, sd | snr exact: bias, sd, gain | snr 1 dB naive: bias, gain "
          "| snr 1 dB interval: bias, gain [95 %] | theory gain |")
    print("|---|---|---|---|---|---|")
    t = np.zeros(n)
    inf = math.inf
    for p in (0.01, 0.05, 0.1, 0.3, 0.6, 0.9):
        ok, snr = stationary_draws(p, batches, n, seed=7)
        q = np.where(ok, REPORT.quantise(np.nan_to_num(snr)), NAN)
        count = run_estimator(EstimatorParams("ewma_time", tau=inf), ok, None, t)[:, -1]
        exact = run_estimator(EstimatorParams("snr", tau=inf, report=None), ok, snr, t)[:, -1]
        naive = run_estimator(EstimatorParams("snr", tau=inf, report=None), ok, q, t)[:, -1]
        inter = run_estimator(EstimatorParams("snr", tau=inf), ok, q, t)[:, -1]

        def b(v: Array, p: float = p) -> str:
            return f"{100 * (v.mean() - p) / p:+.2f} %"

        lo, hi = bootstrap_ratio(count, inter)
        print(f"| {p} | {b(count)}, {count.std():.4f} | {b(exact)}, {exact.std():.4f}, "
              f"{count.var() / exact.var():.2f} | {b(naive)}, {count.var() / naive.var():.2f} | "
              f"{b(inter)}, {count.var() / inter.var():.2f} [{lo:.2f}, {hi:.2f}] | "
              f"{snr_gain(p):.2f} |")
    print(f"\n(bias: relative, of the mean of {batches} batch estimates; its standard error is "
          f"sd / sqrt({batches}) / P_out)\n")


# ---------------------------------------------------------------- asymptotic


def asymptotic_bias(p: float, report: SnrReport, naive: bool, ch: ChannelParams = CH) -> float:
    """Relative bias of the snr estimator's limit for infinitely many i.i.d. packets of a
    link of outage ``p`` whose SNR is reported by ``report``: the expected sufficient
    statistics (each report with its probability), solved with the kernel's own
    ``censored_mle``. ``naive``: reports taken as exact values (their bin centre); else
    as intervals, iterated to the fixed point of the estimator's EM step."""
    g_th = 2.0**ch.delta - 1.0
    gbar = g_th / -math.log1p(-p)
    ep = EstimatorParams("snr", report=report).array()
    r = np.arange(math.ceil(report.min_db / report.step_db) * report.step_db, report.max_db + 1e-9,
                  report.step_db)
    r = np.unique(np.concatenate([[report.min_db], r, [report.max_db]]))
    edges = np.array([E.report_bin_db(float(x), ep) for x in r])
    a = np.maximum(10.0 ** (edges[:, 0] / 10.0), g_th)
    b = 10.0 ** (edges[:, 1] / 10.0)
    keep = b > g_th
    r, a, b = r[keep], a[keep], b[keep]
    prob = np.exp(-a / gbar) - np.exp(-b / gbar)
    q = 1.0 - p
    fin = np.isfinite(b)
    x = -math.log(q)
    for _ in range(200):
        if naive:
            s = float(np.sum(prob * (np.maximum(10.0 ** (r / 10.0), g_th) / g_th - 1.0)))
            k = q
        else:
            w = np.where(fin, (b - a) / g_th, 0.0)
            tm = np.array([E.truncated_mean(float(wi), 1.0 / x) for wi in w])
            s = float(np.sum(prob * (a / g_th - 1.0 + np.where(fin, tm, 0.0))))
            k = float(np.sum(prob[fin]))
        x_new = E.censored_mle(k, p, q, s)
        if abs(x_new - x) <= 1e-15 * x:
            break
        x = x_new
    return (-math.expm1(-x) - p) / p


def asymptotic_section() -> None:
    print("## asymptotic bias of the quantised estimators (infinitely many packets)\n")
    cases = {"1 dB": REPORT, "2 dB": SnrReport(step_db=2.0), "1 dB, clipped at 20 dB": SnrReport(max_db=20.0)}
    print("| P_out | mean SNR (dB) | " + " | ".join(f"{c}: naive / interval" for c in cases) + " |")
    print("|---|---|" + "---|" * len(cases))
    for p in (0.01, 0.05, 0.1, 0.3, 0.6, 0.9):
        cells = [f"{100 * asymptotic_bias(p, rep, True):+.2f} % / {100 * asymptotic_bias(p, rep, False):+.4f} %"
                 for rep in cases.values()]
        print(f"| {p} | {mean_snr_db(p):.1f} | " + " | ".join(cells) + " |")
    print()


# ---------------------------------------------------------------- forgetting


def forgetting_section(quick: bool) -> None:
    links, taus = (100, 40) if quick else (200, 60)
    print(f"## time forgetting: bias and RMS error against f tau ({links} links x {taus} tau, "
          "first 10 tau left out, 1 dB reports)\n")
    print("| P_out | f tau | counting: bias, RMS | snr: bias, RMS | variance ratio |")
    print("|---|---|---|---|---|")
    for p in (0.05, 0.3, 0.6):
        for ftau in (5, 10, 30, 100):
            n = taus * ftau
            ok, snr = stationary_draws(p, links, n, seed=11)
            q = np.where(ok, REPORT.quantise(np.nan_to_num(snr)), NAN)
            t = np.arange(n) / ftau  # tau = 1 s
            res = []
            for ep, s in ((EstimatorParams("ewma_time", tau=1.0), None), (EstimatorParams("snr", tau=1.0), q)):
                v = run_estimator(ep, ok, s, t)[:, 10 * ftau:]
                res.append((100 * (v.mean() - p) / p, math.sqrt(float(np.mean((v - p) ** 2)))))
            print(f"| {p} | {ftau} | {res[0][0]:+.2f} %, {res[0][1]:.4f} | {res[1][0]:+.2f} %, "
                  f"{res[1][1]:.4f} | {(res[0][1] / res[1][1]) ** 2:.2f} |")
    print()


# ---------------------------------------------------------------- step


def step_response(kind: str, p0: float, p1: float, hz: float, links: int, tau: float = 1.0,
                  before: float = 6.0, after: float = 10.0, seed: int = 3) -> tuple[Array, Array]:
    """(t - t_step, mean estimate over ``links`` links) for P_out stepping from ``p0`` to
    ``p1`` at t_step = ``before`` tau (the link moves), 1 dB reports."""
    n = round((before + after) * tau * hz)
    t = np.arange(n) / hz
    t_step = before * tau
    d = np.where(t < t_step, r_x_from_zeta(p0, CH), r_x_from_zeta(p1, CH))
    ok, snr = rayleigh_draws(d, links, seed)
    q = np.where(ok, REPORT.quantise(np.nan_to_num(snr)), NAN)
    v = run_estimator(EstimatorParams(kind, tau=tau), ok, q if kind == "snr" else None, t)  # type: ignore[arg-type]
    return t - t_step, v.mean(axis=0)


def crossing(t: Array, m: Array, tau: float = 1.0, frac: float = 1.0 - math.exp(-1.0),
             levels: tuple[float, float] | None = None) -> float:
    """First time after the step at which the mean estimate has gone ``frac`` of the way
    from its level before (the last 3 tau) to its level at the end (the last 2 tau), or
    between the given ``levels``."""
    pre, post = levels or (m[(t < 0) & (t > -3 * tau)].mean(), m[t > t[-1] - 2 * tau].mean())
    f = (m - pre) / (post - pre)
    k = int(np.argmax((t >= 0) & (f >= frac)))
    return float(t[k])


def predicted_crossing(p0: float, p1: float, frac: float = 1.0 - math.exp(-1.0)) -> float:
    """Time to ``frac`` of a step of the snr estimator for infinitely many packets per
    tau (exact SNR), in units of tau: the expected statistics of the two regimes mixed
    with weights e^{-t/tau} and 1 - e^{-t/tau}."""
    q0, q1 = 1.0 - p0, 1.0 - p1
    x0, x1 = -math.log(q0), -math.log(q1)

    def p_hat(w: float) -> float:
        k = (1.0 - w) * q0 + w * q1
        s = (1.0 - w) * q0 / x0 + w * q1 / x1
        return -math.expm1(-E.censored_mle(k, 1.0 - k, k, s))

    target = p0 + frac * (p1 - p0)
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if (p_hat(mid) - target) * (p1 - p0) < 0:
            lo = mid
        else:
            hi = mid
    return -math.log1p(-0.5 * (lo + hi))


def step_section(quick: bool) -> None:
    print("## step response: time (in tau = 1 s) to 63 % of a step of P_out, 1 dB reports\n")
    print("| step | kind | 10 Hz | 100 Hz | 1 kHz | infinite rate |")
    print("|---|---|---|---|---|---|")
    scale = 0.25 if quick else 1.0
    for p0, p1 in ((0.1, 0.4), (0.4, 0.1), (0.3, 0.35), (0.35, 0.3)):
        for kind in ("ewma_time", "snr"):
            cells = []
            for hz, links in ((10.0, 1600), (100.0, 400), (1000.0, 80)):
                t, m = step_response(kind, p0, p1, hz, max(8, int(links * scale)))
                cells.append(f"{crossing(t, m):.2f}")
            pred = 1.0 if kind == "ewma_time" else predicted_crossing(p0, p1)
            print(f"| {p0} -> {p1} | {kind} | " + " | ".join(cells) + f" | {pred:.2f} |")
    print()


# ---------------------------------------------------------------- correlated fading


def indicator_autocov(p: float, rho: float, lags: int) -> Array:
    """Autocovariance C(k), k = 0..lags, of the loss indicator 1{|h_n|^2 < a}, a =
    -ln(1 - p), of the Gauss-Markov chain of coefficient ``rho``: |h_n|^2 and |h_{n+k}|^2
    are Kibble's bivariate exponential of correlation kappa = rho^{2k}, i.e. independent
    Gamma(N + 1, 1 - kappa) given N ~ Geometric(1 - kappa) (from 0), so
    P(both lost) = sum_n (1 - kappa) kappa^n P(N + 1, a / (1 - kappa))^2."""
    a = -math.log1p(-p)
    out = np.empty(lags + 1)
    out[0] = p * (1.0 - p)
    for k in range(1, lags + 1):
        kap = rho ** (2 * k)
        if kap < 1e-12:
            out[k:] = 0.0
            break
        m = int(60.0 / (1.0 - kap) + 60.0)
        nn = np.arange(m)
        w = (1.0 - kap) * kap**nn
        both = float(np.sum(w * gammainc(nn + 1.0, a / (1.0 - kap)) ** 2))
        out[k] = both - p * p
    return out


def counting_variance(ep: EstimatorParams, c: Array, interval: float) -> float:
    """Variance of a loss-counting estimate in steady state over an input of
    autocovariance ``c`` (samples ``interval`` s apart): exponential weights ``lam^k``
    (ewma, beta, ewma_time) or a window of N equal weights; the raw indicator is c[0]."""
    if ep.kind == "raw":
        return float(c[0])
    k = np.arange(c.size)
    if ep.kind == "window":
        nw = ep.window
        kk = k[:nw]
        return float((c[0] * nw + 2.0 * np.sum((nw - kk[1:]) * c[1:nw])) / nw**2)
    if ep.kind == "ewma":
        lam = 1.0 - ep.alpha
    elif ep.kind == "beta":
        lam = ep.forgetting
    else:
        lam = ep.decay(interval)
    return float((1.0 - lam) / (1.0 + lam) * (c[0] + 2.0 * np.sum(lam ** k[1:] * c[1:])))


def fading_estimators() -> dict[str, EstimatorParams]:
    return {
        "raw": EstimatorParams("raw"),
        "ewma (alpha 0.05)": EstimatorParams("ewma"),
        "window (50)": EstimatorParams("window"),
        "beta (0.95)": EstimatorParams("beta"),
        "ewma_time (tau 1 s)": EstimatorParams("ewma_time", tau=1.0),
        "snr (tau 1 s)": EstimatorParams("snr", tau=1.0),
        "ewma_time (tau 5 s)": EstimatorParams("ewma_time", tau=5.0),
        "snr (tau 5 s)": EstimatorParams("snr", tau=5.0),
    }


def fading_section(quick: bool) -> None:
    p = 0.1
    seconds = 120.0 if quick else 400.0
    burn = 50.0
    links = 16 if quick else 60
    eps = fading_estimators()
    n1k, n100 = int(seconds * 1000), int(seconds * 100)
    rows: list[tuple[str, float, float, list[tuple[float, float, float]]]] = []
    for doppler in (8.0, 45.0):
        ok1, snr1 = fading_draws(p, links, n1k, 1e-3, 5, doppler)
        rho1 = CorrelatedFading(doppler, 1e-3).rho
        cases = [(f"{doppler:g} Hz Doppler, 1 kHz", ok1, snr1, 1e-3, rho1),
                 (f"{doppler:g} Hz Doppler, 1 kHz chain sampled at 100 Hz", ok1[:, ::10],
                  snr1[:, ::10], 1e-2, rho1**10)]
        if doppler == 8.0:
            ok2, snr2 = fading_draws(p, links, n100, 1e-2, 6, doppler)
            cases.append((f"{doppler:g} Hz Doppler, 100 Hz", ok2, snr2, 1e-2,
                          CorrelatedFading(doppler, 1e-2).rho))
        for name, ok, snr, interval, rho in cases:
            rows.append((name, *fading_row(p, ok, snr, interval, rho, burn, eps)))
    for hz in (1000.0, 100.0):
        ok, snr = stationary_draws(p, links, int(seconds * hz), 9)
        rows.append((f"independent, {hz:g} Hz", *fading_row(p, ok, snr, 1.0 / hz, 0.0, burn, eps)))
    head = f"P_out = {p}, {links} links x {seconds:g} s per case, first {burn:g} s left out; 1 dB reports"
    print(f"## correlated fading: RMS error against the true P_out ({head})\n")
    print("| case | |h|^2 corr. time (s) | loss-indicator T_int (s) | " + " | ".join(eps) + " |")
    print("|---|---|---|" + "---|" * len(eps))
    for name, h_corr, t_int, cells in rows:
        txt = [f"{rms:.4f}" + ("" if math.isnan(pred) else f" ({pred:.4f})") for rms, pred, _ in cells]
        print(f"| {name} | {h_corr:.3f} | {t_int:.3f} | " + " | ".join(txt) + " |")
    print("\n(in brackets: the counting estimators' RMS predicted from the exact autocovariance "
          "of the loss indicator; they are unbiased)\n")
    print(f"## correlated fading: bias of the mean estimate, absolute ({head})\n")
    print("| case | " + " | ".join(eps) + " |")
    print("|---|" + "---|" * len(eps))
    for name, _, _, cells in rows:
        print(f"| {name} | " + " | ".join(f"{bias:+.4f}" for _, _, bias in cells) + " |")
    print()


def fading_row(p: float, ok: npt.NDArray[np.bool_], snr: Array, interval: float, rho: float,
               burn: float, eps: dict[str, EstimatorParams]
               ) -> tuple[float, float, list[tuple[float, float, float]]]:
    """|h|^2 correlation time (s), loss-indicator T_int (s), and per estimator (RMS error,
    predicted RMS (counting kinds; NaN for snr), bias) on these packets."""
    q = np.where(ok, REPORT.quantise(np.nan_to_num(snr)), NAN)
    t = np.arange(ok.shape[1]) * interval
    keep = t >= burn
    c = (indicator_autocov(p, rho, int(min(ok.shape[1] - 1, 30.0 / interval))) if rho > 0
         else np.array([p * (1 - p), 0.0]))
    t_int = interval * (1.0 + 2.0 * float(np.sum(c[1:])) / c[0])
    h_corr = interval * (1.0 + rho**2) / (1.0 - rho**2) if rho > 0 else interval
    cells = []
    for ep in eps.values():
        v = run_estimator(ep, ok, q if ep.kind == "snr" else None, t)[:, keep]
        rms = math.sqrt(float(np.mean((v - p) ** 2)))
        pred = NAN if ep.kind == "snr" else math.sqrt(counting_variance(ep, c, interval))
        cells.append((rms, pred, float(v.mean()) - p))
    return h_corr, t_int, cells


SECTIONS = {"iid": iid_section, "asymptotic": asymptotic_section, "forgetting": forgetting_section,
            "step": step_section, "fading": fading_section}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--section", choices=(*SECTIONS, "all"), default="all")
    ap.add_argument("--quick", action="store_true", help="fewer samples (a smoke run)")
    args = ap.parse_args(argv)
    for name, fn in SECTIONS.items():
        if args.section in (name, "all"):
            if name == "asymptotic":
                asymptotic_section()
            else:
                fn(args.quick)  # type: ignore[operator]
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
