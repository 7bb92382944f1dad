"""The defaults ``esc.tuning`` selects (below the user's own keys).

* ``paper``: the printed gains (nothing changed), for every J source.
* ``measured-2026`` (``measured`` is the same): the tuning of
  ``experiments/measured_esc/`` before issue 14, the default until then, kept so that
  old and new can be compared: :data:`MEASURED_2026`.
* ``auto`` (the default): ``paper`` for ``esc.j_source = "model"``; otherwise
  :func:`auto`, which sets the dither and the filters from the beacon rate and the
  outage estimator's time constant, uses the ``normalised`` seeker (the regress slope
  with its gain normalised by J's curvature scale, so that a flatter or steeper J
  converges alike: :mod:`cosim.model.esc`), lags J and its spacing alike, picks the
  outage estimator (the received SNR's, or loss counting where the fading is slower
  than its memory: :func:`estimator`), holds a link through fades
  (``neighbours.hold``) from the radio's fading memory and (``neighbours.fade_hold``) from
  the silences the link's own packets show, counts a sender heard within three beacon
  intervals at least (``neighbours.timeout``, slow beacons), and in a dense team (the range
  rule, which links every pair within reach) seeks on the Gabriel graph of the law's
  links (``neighbours.seek``, :data:`DENSE_SEEK`).

No rule here reads r*, J'' or a constant of the channel's outage (``channel.snr0``,
``nu_p``, ``r_min``): only the beacon rate, the control tick, the estimator and, for
the hold, the fading memory of the radio the designer said the agents fly with.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from cosim.config import agents
from radios.estimators import KINDS as ESTIMATOR_KINDS
from radios.estimators import EstimatorParams
from radios.loss import CorrelatedFading

Cfg = dict[str, dict[str, Any]]
Key = tuple[str, str]

TUNINGS = ("auto", "paper", "measured", "measured-2026")

#: the measured tuning before issue 14 (experiments/measured_esc/ at commit 47e0087):
#: a 10 rad/s dither of 2 m (3 m for packets), demodulation with the inner loop's lag,
#: a frequency of its own per link, r_hat tied to the measured spacing (track), and for
#: noisy J from packets a gain that falls over a link's life
MEASURED_2026: dict[str, dict[str, Any]] = {
    "oracle": {"omega0": 10.0, "a": 2.0, "phase_auto": True, "freq_spread": 0.3,
               "track": 0.5, "band": 0.0, "k": 55.0, "k_decay": 0.0},
    "packets": {"omega0": 10.0, "a": 3.0, "phase_auto": True, "freq_spread": 0.3,
                "track": 0.5, "band": 0.0, "k": 10.0, "k_decay": 5.0},
}

OMEGA_MAX = 20.0  #: fastest dither, rad/s: about the formation loop's bandwidth (14 to 50 rad/s)
SAMPLES_PER_PERIOD = 10.0  #: beacons per dither period, at least
ATTENUATION = 2.0  #: the dither at most this far above the estimator's corner: |1/(1 + j w tau)| >= 0.45
#: the normalised seeker's rate k (1/s) at omega0 = OMEGA_MAX; k scales with omega0. Near the
#: optimum the error decays at k kappa, kappa = r*^2 |J''| / J* (6.2 for the default channel)
K_ORACLE = 0.3
K_PACKETS = 0.3
A_SHADOWED = 5.0  #: m: the dither amplitude of J from packets under shadowing (:func:`dither_amplitude`)
K_DECAY_PACKETS = 5.0  #: s: the gain of a link falls as 1 / (1 + age / k_decay) (packet noise), the age
#: counted only while the link is near its optimum (decay_clock = "settled": a link born far away keeps its
#: gain) where the fading is independent over the estimator's memory; over its life where the fading is
#: slower (a fade then holds the gradient's sign for a second and would keep the gain up)
TAU_SNR = 0.05  #: s: the snr estimator's memory, at least
TAU_COUNT = 0.02  #: s: the counting estimator's memory, at least
FADES_PER_TAU = 10.0  #: the snr estimator's memory spans this many of the fading's correlation times
TAU_SNR_MAX = 5.0  #: s: fading whose FADES_PER_TAU memories outlast this is counted, not measured
#: s: the snr estimator's memory at most this, however slow the fading (issue 29: the dither follows the
#: estimator, 2 / lag, and a slower one leaves the seeker too slow: at 3 Hz Doppler a 1.41 s memory
#: ends 60 s at 12 % median error, 0.5 s at 1.7 to 3 %)
TAU_FADES_MAX = 0.5
#: s: and its ten beacons at most this where the graph changes (a rule other than ``fixed``): a link of the
#: Gabriel graph lives seconds, and at 10 Hz ten beacons (1 s, a 2 rad/s dither) left its seeker too slow to
#: reach r* within them (wirelesshart TDMA, 120 s, Gabriel, seeds 11 to 15: 1 s 2.97 % / 14.6 %, 0.5 s
#: 1.85 % / 7.4 %; on the fixed chain 1 s is the better, 1.64 % / 4.8 % against 2.78 % / 7.4 %)
TAU_BEACONS_CHANGING = 0.5
#: a link is held through silences this many times the mean of those its sender has shown: the longest of
#: 10^4 Clarke fades is about 10 mean fade durations (experiments/measured_esc/fades.py: 1e-4 of them beyond 10,
#: none beyond 15), and twice that because the mean a link has learnt is of the fades it had, at an outage level
#: that moved since (a chain link heard first at 40 m: its mean fade 0.09 s at P = 0.05, 0.21 s at P = 0.2);
#: with 10, 1 Hz Doppler, chain, seeds 11 and 14 each lost a link to a fade of 12 and 11 of its learnt means
FADE_HOLD = 20.0
HOLD_COHERENCE = 1.5  #: a link is held through silences of this many fading correlation times
RATE_MAX = 10.0  #: m/s: a link born late and long (a Gabriel witness gone) gets to r* within seconds
RATE_MAX_SLOW_FADING = 5.0  #: m/s, where the fading outlasts the estimator: a fade's false slope moves r_hat less
RESUME = 2.0  #: s: a link born again this soon after its death keeps its estimate (Gabriel witnesses come and go)
HOLD_BEACONS = 5.0  #: and through this many beacon intervals (at 10 Hz one lost beacon outlasts a 0.1 s timeout)
HOLD_MAX = 10.0  #: s: but no longer than this (a static channel, Doppler 0, never decorrelates)
#: a sender counts as heard (its link's seeker runs) within at least this many beacon intervals: at 10 Hz a TDMA
#: superframe delays a beacon by up to an interval, so the latest one visible is up to two intervals old, and a
#: 0.1 s timeout held some links (their seekers standing still) most of the time (issue 29)
TIMEOUT_BEACONS = 3.0
#: the graph the seeker runs on under the range rule (issue 29): its links' spacings are coupled (ten
#: agents in the plane cannot all be r* apart), the Gabriel graph's can be set (experiments/measured_esc)
DENSE_SEEK = {"range": "gabriel"}


def defaults(cfg: Cfg, user: dict[Key, Any], why: dict[Key, str] | None = None) -> dict[Key, Any]:
    """The defaults that ``esc.tuning`` selects for this configuration: ``cfg`` holds the
    schema's and the scenario's defaults, ``user`` the user's own keys (which win);
    ``why``, when given, receives the rule that chose each key (:func:`explain`)."""

    def get(sec: str, key: str) -> Any:
        return user.get((sec, key), cfg[sec][key])

    src, tuning = get("esc", "j_source"), get("esc", "tuning")
    if tuning == "paper" or (src == "model" and tuning == "auto"):
        return {}
    if tuning in ("measured", "measured-2026"):
        values = MEASURED_2026["oracle" if src == "model" else src]
        if why is not None:
            why |= {("esc", k): f"the measured tuning before issue 14 (MEASURED_2026[{'oracle' if src == 'model' else src!r}])"
                    for k in values}
        return {("esc", k): v for k, v in values.items()}
    return auto(cfg, user, src, why)


def auto(cfg: Cfg, user: dict[Key, Any], src: str, why: dict[Key, str] | None = None) -> dict[Key, Any]:
    """``esc.tuning = "auto"`` for J at the true spacing (``src``: oracle or packets),
    from the values the run will have (the user's, else the tuning's, else the defaults);
    ``why``, when given, receives the rule that chose each key (:func:`explain`)."""

    def get(sec: str, key: str) -> Any:
        return user.get((sec, key), out.get((sec, key), cfg[sec][key]))

    out: dict[Key, Any] = {}
    interval = 1.0 / get("radio", "beacon_hz")
    memory = fading_memory_s(get, interval)
    why = {} if why is None else why
    out |= estimator(interval, memory, why, changing=graph_changes(get("neighbours", "rule")))
    lag = 0.0
    if src == "packets":
        lag = estimator_lag({k: get("estimator", k) for k in ("kind", "alpha", "window", "forgetting", "tau", "params")},
                            interval)
    w = min(OMEGA_MAX, 2.0 * math.pi / (SAMPLES_PER_PERIOD * interval))
    if lag > 0.0:
        w = min(w, ATTENUATION / lag)
    why[("esc", "omega0")] = (f"omega0 = min({OMEGA_MAX:g} rad/s (the formation loop's bandwidth), 2 pi / "
                              f"({SAMPLES_PER_PERIOD:g} beacon intervals) = {2.0 * math.pi / (SAMPLES_PER_PERIOD * interval):.4g}"
                              + (f", {ATTENUATION:g} / the estimator's lag {lag:.4g} s = {ATTENUATION / lag:.4g}"
                                 if lag > 0.0 else "") + f") = {w:.4g} rad/s")
    w = user.get(("esc", "omega0"), w)  # a dither of the user's: the filters and the gain follow it
    k = (K_PACKETS if src == "packets" else K_ORACLE) * w / OMEGA_MAX
    a, why[("esc", "a")] = dither_amplitude(cfg, user, src)
    why[("esc", "k")] = (f"the normalised seeker, k = {K_PACKETS if src == 'packets' else K_ORACLE:g} x omega0 / "
                         f"{OMEGA_MAX:g} = {k:.4g} 1/s, omega_l = 0.4 omega0, omega_h = 0.1 omega0")
    for key in ("variant", "omega_l", "omega_h"):
        why[("esc", key)] = why[("esc", "k")]
    why[("esc", "freq_spread")] = "each link its own dither frequency within omega0 (1 +- 0.3)"
    out |= {
        ("esc", "variant"): "normalised", ("esc", "omega0"): w, ("esc", "omega_l"): 0.4 * w,
        ("esc", "omega_h"): 0.1 * w, ("esc", "a"): a,
        ("esc", "k"): k, ("esc", "k_decay"): K_DECAY_PACKETS if src == "packets" else 0.0,
        ("esc", "freq_spread"): 0.3, ("esc", "track"): 0.5, ("esc", "band"): 0.0,
        ("esc", "lag_match"): src == "packets", ("esc", "resume"): RESUME,
    }
    fast = memory < get("estimator", "tau")  # the fading independent over the estimator's memory
    out |= {
        ("esc", "rate_max"): RATE_MAX if fast else RATE_MAX_SLOW_FADING,
        ("esc", "decay_clock"): "settled" if fast else "life",
    }
    why[("esc", "k_decay")] = why[("esc", "decay_clock")] = why[("esc", "rate_max")] = (
        (f"k_decay = {K_DECAY_PACKETS:g} s (packet noise)" if src == "packets" else "constant gain (k_decay = 0)")
        + (f"; the fading memory {memory:.4g} s is {'shorter' if fast else 'not shorter'} than the estimator's "
           f"tau {get('estimator', 'tau'):.4g} s: decay clock {'settled' if fast else 'life'}, "
           f"rate_max {RATE_MAX if fast else RATE_MAX_SLOW_FADING:g} m/s"))
    if src == "packets" and get("estimator", "kind") == "snr":
        out[("esc", "dither")] = "measured"
        why[("esc", "dither")] = ("esc.dither = measured (J from packets, the snr estimator): each link's amplitude "
                                  "from the coherence time it measures, esc.a where it measures none")
    links(get, out, interval, memory, why)
    return out


def dither_amplitude(cfg: Cfg, user: dict[Key, Any], src: str) -> tuple[float, str]:
    """The dither amplitude (m) and its rule: 2 m (oracle), 3 m (packets), and
    :data:`A_SHADOWED` for J from packets under shadowing (``radio.shadowing.sigma_db`` > 0,
    the designer's radio): where the link's optimum moves with its places, a wider swing
    finds the optimum of J over it with less of the field's ripple (issue 29,
    experiments/measured_esc/README.md: tuning seeds 1 and 2, 4 and 8 dB, chain and Gabriel)."""
    sigma = user.get(("radio", "shadowing.sigma_db"), cfg["radio"]["shadowing"]["sigma_db"])
    if src != "packets":
        return 2.0, f"a = 2 m (J from {src})"
    if sigma > 0:
        return A_SHADOWED, f"a = {A_SHADOWED:g} m (J from packets under shadowing, sigma = {sigma:g} dB)"
    return 3.0, "a = 3 m (J from packets)"


def links(get: Callable[[str, str], Any], out: dict[Key, Any], interval: float, memory: float,
          why: dict[Key, str]) -> None:
    """The links' lifetime and graph of :func:`auto`, into its ``out`` (which ``get`` reads, the
    user's values first): the timeout (s) at least three beacon intervals of ``interval`` s, the
    hold through fades from the fading memory ``memory`` (s) and from the silences a link's own
    packets show, and the seeker on a sparser graph in a dense team."""
    if TIMEOUT_BEACONS * interval > get("neighbours", "timeout"):  # slow beacons: age is not silence
        out[("neighbours", "timeout")] = TIMEOUT_BEACONS * interval
        why[("neighbours", "timeout")] = (f"timeout = {TIMEOUT_BEACONS:g} beacon intervals = "
                                          f"{TIMEOUT_BEACONS * interval:.4g} s (slow beacons: a beacon's age is not silence)")
    # under correlated fading a silence within the estimator's memory is a fade, not a death
    fade = get("estimator", "tau") if memory > 0.0 else 0.0
    hold = min(max(HOLD_COHERENCE * memory, HOLD_BEACONS * interval, fade), HOLD_MAX)
    why[("neighbours", "hold")] = (
        f"hold = min(max({HOLD_COHERENCE:g} fading memories = {HOLD_COHERENCE * memory:.4g} s, {HOLD_BEACONS:g} "
        f"beacon intervals = {HOLD_BEACONS * interval:.4g} s, the estimator's tau under correlated fading = "
        f"{fade:.4g} s), {HOLD_MAX:g} s) = {hold:.4g} s" + ("" if hold > get("neighbours", "timeout")
                                                          else ": not above the timeout, no hold"))
    if hold > get("neighbours", "timeout"):
        out[("neighbours", "hold")] = hold
    if get("neighbours", "rule") in DENSE_SEEK:
        out[("neighbours", "seek")] = DENSE_SEEK[get("neighbours", "rule")]
        why[("neighbours", "seek")] = (f"seek = {DENSE_SEEK[get('neighbours', 'rule')]}: under the "
                                       f"{get('neighbours', 'rule')} rule the spacings are coupled (a dense team), "
                                       f"so the seeker runs on the sparser graph")
    # and, where the fading has a memory, through the fades the link's own packets show: FADE_HOLD mean
    # silences (the longest of 2,000 to 20,000 Rayleigh fades is 7 to 10 mean fade durations, at every
    # level and Doppler; twice that for a mean learnt at another outage level). Where it has none a silence is a collision run or a death, not a fade: CSMA at
    # 50 Hz, chain, seeds 11 to 15, worst link 9.3 % without, 12.7 % with (seed 13: 9.1 -> 25 %)
    if memory > 0.0:
        out[("neighbours", "fade_hold")] = FADE_HOLD
    why[("neighbours", "fade_hold")] = (
        f"fade_hold = {FADE_HOLD:g} mean silences of the link's own packets (the longest Rayleigh fade of "
        f"thousands: about 10 mean fade durations, twice that for a mean learnt at another outage level)" if memory > 0.0 else
        "no fade hold: the fading has no memory (a silence is a collision run or a death)")


def estimator(interval: float, memory: float, why: dict[Key, str] | None = None,
              changing: bool = False) -> dict[Key, Any]:
    """The outage estimator: the received SNR's (``snr``) where the fading is independent
    from packet to packet over its memory ``tau`` (at least 50 ms and 10 beacons, whose
    small-sample bias is then about 2 %; where the graph is ``changing``, the links coming
    and going, the 10 beacons at most :data:`TAU_BEACONS_CHANGING`); loss counting by time
    (``ewma_time``, 20 ms or two beacons) where the radio's fading memory ``memory`` (s) is
    so long that the snr estimator could not average :data:`FADES_PER_TAU` of them within
    :data:`TAU_SNR_MAX`: the SNR then measures the fade more than the link (a Jensen bias,
    radios/ESTIMATORS.md). Fades shorter than that (Clarke fading at a few Hz of Doppler and
    more) the snr estimator averages over ``FADES_PER_TAU`` fading memories."""
    why = {} if why is None else why
    if FADES_PER_TAU * memory <= TAU_SNR_MAX:  # independent fading, or fades short enough to average
        tau = max(snr_floor(interval, changing), min(FADES_PER_TAU * memory, TAU_FADES_MAX))
        said = (f"min(10 beacon intervals = {10.0 * interval:.4g} s, {TAU_BEACONS_CHANGING:g} s where the graph "
                f"changes) = {min(10.0 * interval, TAU_BEACONS_CHANGING):.4g} s" if changing
                else f"10 beacon intervals = {10.0 * interval:.4g} s")
        why[("estimator", "kind")] = why[("estimator", "tau")] = (
            f"snr (the received SNR): {FADES_PER_TAU:g} fading memories of {memory:.4g} s fit in {TAU_SNR_MAX:g} s; "
            f"tau = max({TAU_SNR:g} s, {said}, min({FADES_PER_TAU:g} fading "
            f"memories = {FADES_PER_TAU * memory:.4g} s, {TAU_FADES_MAX:g} s)) = {tau:.4g} s")
        return {("estimator", "kind"): "snr", ("estimator", "tau"): tau}
    tau = max(TAU_COUNT, 2.0 * interval)
    why[("estimator", "kind")] = why[("estimator", "tau")] = (
        f"ewma_time (loss counting): {FADES_PER_TAU:g} fading memories of {memory:.4g} s exceed {TAU_SNR_MAX:g} s "
        f"(the SNR would measure the fade); tau = max({TAU_COUNT:g} s, 2 beacon intervals = {2.0 * interval:.4g} s) "
        f"= {tau:.4g} s")
    return {("estimator", "kind"): "ewma_time", ("estimator", "tau"): tau}


def estimator_lag(est: dict[str, Any], interval: float) -> float:
    """Mean lag (s) behind its input of the outage estimator with the keys ``est`` (a user's:
    the lag it declares, :func:`cosim.config.agents.user_estimator_lag`)."""
    if est["kind"] not in ESTIMATOR_KINDS:
        return agents.user_estimator_lag({"estimator": est})
    e = EstimatorParams(kind=est["kind"], alpha=est["alpha"], window=est["window"],
                        forgetting=est["forgetting"], tau=est["tau"])
    return e.lag_s(interval)


CLARKE_COHERENCE = 0.423  #: Clarke fading's coherence time is this over the Doppler (s Hz; Rappaport, eq. 5.40c)


def fading_memory_s(get: Any, interval: float) -> float:
    """Correlation time (s) of the fading power |h|^2 of the configured radio: 0 for
    independent fading; for ``radio.outage = "correlated"`` with Clarke fading (a
    function of time) its coherence time ``0.423 / f_D``, 53 ms at 8 Hz (the integral of
    its power correlation ``J0^2(2 pi f_D t)`` over a 0.1 to 0.5 s window is 41 to 62 ms);
    with the per-beacon Gauss-Markov chain (``radio.fading_model = "gauss-markov"``,
    ``rho = J0(2 pi f_D T)``) ``T (1 + rho^2) / (1 - rho^2)``, 1.58 s for 8 Hz at 1 kHz."""
    if get("radio", "outage") != "correlated":
        return 0.0
    f_d = float(get("radio", "doppler_hz"))
    if get("radio", "fading_model") == "clarke":
        return CLARKE_COHERENCE / f_d if f_d > 0 else math.inf
    rho = CorrelatedFading(f_d, interval).rho
    if rho * rho >= 1.0:
        return math.inf
    return interval * (1.0 + rho * rho) / (1.0 - rho * rho)


def graph_changes(rule: str) -> bool:
    """Whether the links of neighbour rule ``rule`` come and go as the agents move (every rule
    but ``fixed``): the snr estimator's floor is then capped (:func:`snr_floor`)."""
    return rule != "fixed"


def snr_floor(interval: float, changing: bool) -> float:
    """The snr estimator's memory at least (s): 50 ms and ten beacon intervals of ``interval``
    s, the ten beacons at most :data:`TAU_BEACONS_CHANGING` where the graph is ``changing``
    (:func:`estimator`)."""
    beacons = 10.0 * interval
    return max(TAU_SNR, min(beacons, TAU_BEACONS_CHANGING) if changing else beacons)


def measured_memory(interval: float, changing: bool = False) -> tuple[float, float, float]:
    """``estimator.memory = "measured"``: the rule of :func:`estimator` for the snr estimator's memory,
    per link from the coherence time it measures (:mod:`cosim.model.coherence`) rather than from the
    configured radio: ``(FADES_PER_TAU, lower, upper)``, the memory ``max(lower, min(FADES_PER_TAU T_c,
    upper))`` s, ``lower`` :func:`snr_floor` (``changing``: the graph changes), ``upper = TAU_FADES_MAX``."""
    return FADES_PER_TAU, snr_floor(interval, changing), TAU_FADES_MAX


#: s: esc.dither = "measured": a link dithers by a0 sqrt(T_c / DITHER_T0) (a0: esc.a), T_c the coherence time it
#: measures; at 0.15 s (3 Hz Doppler: 0.141 s) and faster fading a0 (chosen on seeds 1 and 2,
#: experiments/measured_esc/README.md: the rows at 3 Hz and faster keep auto's 3 m)
DITHER_T0 = 0.15
#: and at most this many a0 (6 m for auto's 3: the dither that met the 1 Hz chain, targets/doppler1_a6_*.toml;
#: 1 Hz Doppler, 0.423 s, asks 1.68 a0)
DITHER_GROWTH = 2.0
DITHER_TAU = 2.0  #: s: a link's amplitude follows the law low-passed over this (a jump of a would step the spacing command)


def measured_dither(a0: float) -> tuple[float, float, float]:
    """``esc.dither = "measured"``: the law of each link's dither amplitude from the coherence time
    ``T_c`` (s) it measures, ``a = a0 sqrt(T_c / t0)`` within ``[a0, a_max]`` (m; ``a0`` = esc.a),
    low-passed over ``tau`` s: ``(t0, a_max, tau)`` = (:data:`DITHER_T0`, :data:`DITHER_GROWTH` a0,
    :data:`DITHER_TAU`). Over a window W the outage estimate has some W / T_c independent samples and
    the regression slope's noise falls as 1 / a: a wider swing on a slower link keeps the slope's
    noise that of a link at ``t0``; the normalised seeker's speed does not depend on a (it divides
    by the spacing's variance), so the swing buys information, not speed (cosim/docs/model.md section 7)."""
    return DITHER_T0, DITHER_GROWTH * a0, DITHER_TAU


#: what :func:`explain` reports, by part: the keys that ran
PARTS: dict[str, tuple[Key, ...]] = {
    "estimator": (("estimator", "kind"), ("estimator", "tau")),
    "dither": (("esc", "a"), ("esc", "omega0"), ("esc", "freq_spread")),
    "gains": (("esc", "variant"), ("esc", "k"), ("esc", "omega_l"), ("esc", "omega_h"), ("esc", "k_decay"),
              ("esc", "decay_clock"), ("esc", "rate_max")),
    "links": (("neighbours", "timeout"), ("neighbours", "hold"), ("neighbours", "fade_hold"), ("neighbours", "seek"),
              ("neighbours", "seek_age"), ("neighbours", "seek_clock"),
              ("neighbours", "seek_young")),
}


def explain(table: Cfg, coherence: npt.NDArray[np.float64] | None = None,
            dither: npt.NDArray[np.float64] | None = None) -> dict[str, Any]:
    """What ran and why, for ``summary.json``'s ``tuning`` section, from a resolved ``table``:
    ``tuning`` and ``j_source``, then per part of :data:`PARTS` its values (s, m, rad/s, 1/s
    as in the schema) and ``why``: the rules of ``esc.tuning`` that chose them, and for a
    value the tuning did not choose ``"<key>: configuration"`` (the file's, ``--set``'s or
    the scenario's) or ``"<key>: schema default"``; the estimator's part adds ``lag_s``,
    its mean lag (s), and ``memory`` (``estimator.memory``; ``measured`` adds its rule to ``why``). The tuning is run again on ``table`` with the keys that differ from
    its choice held as the user's (one at a time, in the order the rules read them: a
    dither that follows a user's estimator is still the rule's), so that its rules see what
    the run saw; a value the user set equal to the rule's is reported as the rule's. With
    ``coherence`` (s, per link alive at the end: what each measured), the estimator's part adds
    ``coherence_s`` (:func:`coherence_section`). The dither's part adds ``per_link`` (``esc.dither``;
    ``measured`` adds its law to ``why``) and, with ``dither`` (m, per link alive at the end: the
    amplitude each ran), ``a_links_m``: how many links, their median, 10th and 90th percentiles, least
    and largest (:func:`spread`)."""
    from cosim.config.schema import defaults as schema_defaults

    base = schema_defaults()
    user: dict[Key, Any] = {}
    while True:  # the first key (in the rules' order) that is not the tuning's is the user's, until none
        why: dict[Key, str] = {}
        chosen = defaults(table, user, why)
        mine = [k for k, v in chosen.items() if k not in user and table[k[0]][k[1]] != v]
        if not mine:
            break
        user[mine[0]] = table[mine[0][0]][mine[0][1]]

    def reason(k: Key) -> str:
        value = table[k[0]][k[1]]
        if k in why and k not in user and (k in chosen or value == base[k[0]][k[1]]):
            return why[k]
        return f"{k[0]}.{k[1]}: " + ("schema default" if value == base[k[0]][k[1]] else "configuration")

    out: dict[str, Any] = {"tuning": table["esc"]["tuning"], "j_source": table["esc"]["j_source"]}
    if not chosen and not why:
        out["rule"] = ("paper: the printed gains, nothing changed" if table["esc"]["tuning"] == "paper"
                       else "auto with J from the model: the paper's gains, nothing changed")
    for part, keys in PARTS.items():
        out[part] = {key: table[s][key] for s, key in keys} | {"why": "; ".join(dict.fromkeys(map(reason, keys)))}
    out["estimator"]["lag_s"] = estimator_lag(table["estimator"], 1.0 / table["radio"]["beacon_hz"])
    out["estimator"]["memory"] = table["estimator"]["memory"]
    if table["estimator"]["memory"] == "measured":
        fades, lo, hi = measured_memory(1.0 / table["radio"]["beacon_hz"], graph_changes(table["neighbours"]["rule"]))
        out["estimator"]["why"] += (f"; estimator.memory = measured: per link tau = max({lo:.4g} s, min({fades:g} x the "
                                    f"coherence time it measures from its received SNR, {hi:g} s)), not the tau above "
                                    f"(lag_s is that tau's; the dither and the gains keep it)")
    if coherence is not None:
        out["estimator"]["coherence_s"] = coherence_section(table, coherence)
    out["dither"]["per_link"] = table["esc"]["dither"]
    out["dither"]["why"] += "; " + reason(("esc", "dither"))
    if table["esc"]["dither"] == "measured":
        t0, a_max, tau = measured_dither(table["esc"]["a"])
        out["dither"]["why"] += (f"; esc.dither = measured: per link a = a sqrt(T_c / {t0:g} s) within [{table['esc']['a']:g}, "
                                 f"{a_max:g}] m, T_c the coherence time it measures from its received SNR (a at its "
                                 f"birth, then low-passed over {tau:g} s; a where it has measured none), not the a above")
    if dither is not None:
        out["dither"]["a_links_m"] = spread(dither)
    return out


def spread(values: npt.NDArray[np.float64]) -> dict[str, Any]:
    """How many ``values`` (one per link), their median, 10th and 90th percentiles, least and largest
    (None without any)."""
    c = np.asarray(values, dtype=np.float64)
    q = (None,) * 5 if c.size == 0 else tuple(float(v) for v in np.quantile(c, (0.5, 0.1, 0.9, 0.0, 1.0)))
    return {"links": int(c.size), **dict(zip(("median", "q10", "q90", "min", "max"), q, strict=True))}


def coherence_section(table: Cfg, coherence: npt.NDArray[np.float64]) -> dict[str, Any]:
    """The fading's coherence time (s): ``configured``, the configured radio's fading memory
    (:func:`fading_memory_s`; 0: independent fading, None: a static channel), and ``measured``,
    over the links alive at the end, what each measured from its own received SNR
    (:mod:`cosim.model.coherence`): how many links, their median, 10th and 90th percentiles,
    least and largest (None without links)."""
    configured = fading_memory_s(lambda sec, key: table[sec][key], 1.0 / table["radio"]["beacon_hz"])
    return {"configured": configured if math.isfinite(configured) else None, "measured": spread(coherence)}
