"""Bad parameters raise ValueError naming the parameter and the offending value."""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from radios import (
    Blackout,
    ChannelParams,
    CorrelatedFading,
    DelayModel,
    GilbertElliott,
    Radio,
    RadioParams,
    index,
    outage,
    preset,
    r_x_from_zeta,
    shape,
)
from radios.airtime import DOT11G, Phy
from radios.estimators import EstimatorParams, crlb_variance, snr_gain
from radios.mac import Csma, Reception, Tdma, make_mac
from radios.radio import SnrReport
from radios.shadowing import Shadowing

NAN = math.nan
P = ChannelParams()


def named(name: str, value: str) -> str:
    """Regex: the parameter's name, then (later in the message) the value."""
    return re.escape(name) + r".*" + re.escape(value)


CASES: list[tuple[str, Callable[[], Any], str]] = [
    # negative delay
    ("latency<0", lambda: DelayModel(latency=-0.001), named("delay.latency", "-0.001")),
    ("jitter<0", lambda: DelayModel("uniform", jitter=-0.5), named("delay.jitter", "-0.5")),
    ("jitter_mean<0", lambda: DelayModel("exponential", jitter=0.1, jitter_mean=-2.0),
     named("delay.jitter_mean", "-2.0")),
    ("jitter_std<0", lambda: DelayModel("normal", jitter=0.1, jitter_std=-1.0),
     named("delay.jitter_std", "-1.0")),
    ("normal std 0", lambda: DelayModel("normal", jitter=0.1, jitter_std=0.0),
     named("delay.jitter_std", "0.0")),
    ("delay kind", lambda: DelayModel("gamma"), named("delay kind", "'gamma'")),  # type: ignore[arg-type]
    # probabilities outside [0, 1]
    ("extra_loss>1", lambda: RadioParams(extra_loss=1.5), named("radio.extra_loss", "1.5")),
    ("extra_loss<0", lambda: RadioParams(extra_loss=-0.1), named("radio.extra_loss", "-0.1")),
    ("p_gb<0", lambda: GilbertElliott(p_gb=-0.2), named("burst.p_gb", "-0.2")),
    ("p_bg>1", lambda: GilbertElliott(p_bg=1.01), named("burst.p_bg", "1.01")),
    ("loss_bad>1", lambda: GilbertElliott(loss_bad=2.0), named("burst.loss_bad", "2.0")),
    ("loss_good<0", lambda: GilbertElliott(loss_good=-1.0), named("burst.loss_good", "-1.0")),
    ("p_gb+p_bg=0", lambda: GilbertElliott(p_gb=0.0, p_bg=0.0), named("burst.p_gb", "0.0")),
    ("mean_loss", lambda: GilbertElliott.with_mean_loss(1.2, 3.0), named("burst.mean_loss", "1.2")),
    ("mean_burst", lambda: GilbertElliott.with_mean_loss(0.1, 0.5),
     named("burst.mean_burst", "0.5")),
    ("zeta>1", lambda: r_x_from_zeta(1.5, P), named("zeta", "1.5")),
    ("zeta=0", lambda: r_x_from_zeta(0.0, P), named("zeta", "0.0")),
    # r <= 0
    ("outage r=0", lambda: outage(0.0, P), named("distance r", "0.0")),
    ("outage r<0", lambda: outage(-5.0, P), named("distance r", "-5.0")),
    ("index r<0 in array", lambda: index(np.array([10.0, -1.0]), P), named("distance r", "-1.")),
    ("shape r=0", lambda: shape(np.zeros(3), P), named("distance r", "0.")),
    ("r_min=0", lambda: ChannelParams(r_min=0.0), named("channel.r_min", "0.0")),
    ("r_x<0", lambda: ChannelParams(r_x=-150.0), named("channel.r_x", "-150.0")),
    ("r0=0", lambda: ChannelParams(r0=0.0), named("channel.r0", "0.0")),
    ("snr0<0", lambda: ChannelParams(snr0=-1e7), named("channel.snr0", "-10000000.0")),
    ("delta<0", lambda: ChannelParams(delta=-1.0), named("channel.delta", "-1.0")),
    ("nu_p=0", lambda: ChannelParams(nu_p=0.0), named("channel.nu_p", "0.0")),
    ("nu_s<0", lambda: ChannelParams(nu_s=-4.0), named("channel.nu_s", "-4.0")),
    ("j_scale=0", lambda: ChannelParams(j_scale=0.0), named("channel.j_scale", "0.0")),
    ("cutoff=0", lambda: RadioParams(cutoff=0.0), named("radio.cutoff", "0.0")),
    # NaN and infinity
    ("delta nan", lambda: ChannelParams(delta=NAN), named("channel.delta", "nan")),
    ("snr0 inf", lambda: ChannelParams(snr0=math.inf), named("channel.snr0", "inf")),
    ("outage r nan", lambda: outage(NAN, P), named("distance r", "nan")),
    ("latency nan", lambda: DelayModel(latency=NAN), named("delay.latency", "nan")),
    ("extra_loss nan", lambda: RadioParams(extra_loss=NAN), named("radio.extra_loss", "nan")),
    ("p_gb nan", lambda: GilbertElliott(p_gb=NAN), named("burst.p_gb", "nan")),
    ("doppler nan", lambda: CorrelatedFading(doppler_hz=NAN), named("fading.doppler_hz", "nan")),
    ("zeta nan", lambda: r_x_from_zeta(NAN, P), named("zeta", "nan")),
    ("blackout start nan", lambda: Blackout(NAN, 1.0, agent=0), named("blackout.start", "nan")),
    ("alpha nan", lambda: EstimatorParams(alpha=NAN), named("estimator.alpha", "nan")),
    # not numbers at all
    ("delta str", lambda: ChannelParams(delta="2"), named("channel.delta", "'2'")),  # type: ignore[arg-type]
    ("latency bool", lambda: DelayModel(latency=True), named("delay.latency", "True")),
    # unknown names
    ("unknown preset", lambda: preset("lte-v2x"), named("unknown delay preset", "'lte-v2x'")),
    ("estimator kind", lambda: EstimatorParams(kind="kalman"),  # type: ignore[arg-type]
     named("estimator.kind", "'kalman'")),
    ("outage model", lambda: RadioParams(outage="nakagami"),  # type: ignore[arg-type]
     named("radio.outage", "'nakagami'")),
    ("correlated w/o fading", lambda: RadioParams(outage="correlated"), "radio.fading"),
    # estimator parameters
    ("alpha=0", lambda: EstimatorParams(alpha=0.0), named("estimator.alpha", "0.0")),
    ("alpha>1", lambda: EstimatorParams(alpha=1.5), named("estimator.alpha", "1.5")),
    ("window=0", lambda: EstimatorParams(window=0), named("estimator.window", "0")),
    ("window float", lambda: EstimatorParams(window=2.5), named("estimator.window", "2.5")),  # type: ignore[arg-type]
    ("forgetting=1", lambda: EstimatorParams(forgetting=1.0), named("estimator.forgetting", "1.0")),
    ("prior<0", lambda: EstimatorParams(prior_loss=-1.0), named("estimator.prior_loss", "-1.0")),
    ("priors 0", lambda: EstimatorParams(prior_success=0.0, prior_loss=0.0),
     named("estimator.prior_success", "0.0")),
    # time forgetting and the SNR estimator
    ("tau=0", lambda: EstimatorParams("ewma_time", tau=0.0), named("estimator.tau", "0.0")),
    ("tau<0", lambda: EstimatorParams("snr", tau=-2.0), named("estimator.tau", "-2.0")),
    ("tau<0 other kind", lambda: EstimatorParams("ewma", tau=-1.0), named("estimator.tau", "-1.0")),
    ("tau nan", lambda: EstimatorParams("snr", tau=NAN), named("estimator.tau", "nan")),
    ("tau -inf", lambda: EstimatorParams("snr", tau=-math.inf), named("estimator.tau", "-inf")),
    ("tau str", lambda: EstimatorParams("snr", tau="1"), named("estimator.tau", "'1'")),  # type: ignore[arg-type]
    ("delta=0 snr", lambda: EstimatorParams("snr", delta=0.0), named("estimator.delta", "0.0")),
    ("delta<0", lambda: EstimatorParams("ewma", delta=-1.0), named("estimator.delta", "-1.0")),
    ("delta inf", lambda: EstimatorParams("snr", delta=math.inf), named("estimator.delta", "inf")),
    ("report type", lambda: EstimatorParams("snr", report=1.0),  # type: ignore[arg-type]
     named("estimator.report", "1.0")),
    ("lag_samples timed", lambda: EstimatorParams("snr").lag_samples, named("estimator.kind", "'snr'")),
    ("variance_factor timed", lambda: EstimatorParams("ewma_time").variance_factor(),
     named("estimator.kind", "'ewma_time'")),
    ("lag_s interval=0", lambda: EstimatorParams("snr").lag_s(0.0), named("interval", "0.0")),
    ("lag_s interval<0", lambda: EstimatorParams("ewma").lag_s(-0.01), named("interval", "-0.01")),
    ("variance p>1", lambda: EstimatorParams("snr").variance(1.5, 0.01), named("p", "1.5")),
    ("variance interval nan", lambda: EstimatorParams("beta").variance(0.1, NAN), named("interval", "nan")),
    ("crlb p=0", lambda: crlb_variance(0.0), named("p", "0.0")),
    ("snr_gain p=1", lambda: snr_gain(1.0), named("p", "1.0")),
    # fading, blackouts, radio
    ("doppler<0", lambda: CorrelatedFading(doppler_hz=-8.0), named("fading.doppler_hz", "-8.0")),
    ("interval=0", lambda: CorrelatedFading(interval_s=0.0), named("fading.interval_s", "0.0")),
    ("fading model", lambda: CorrelatedFading(model="jakes"), named("fading.model", "'jakes'")),  # type: ignore[arg-type]
    ("fading terms<8", lambda: CorrelatedFading(terms=4), named("fading.terms", "4")),
    ("fading terms=0", lambda: CorrelatedFading(terms=0), named("fading.terms", "0")),
    ("blackout end<=start", lambda: Blackout(2.0, 1.0, agent=0), named("blackout.end", "1.0")),
    ("blackout no target", lambda: Blackout(0.0, 1.0), "blackout needs exactly one of"),
    ("seed<0", lambda: Radio(RadioParams(), -1, 3), named("seed", "-1")),
    ("seed>=2^63", lambda: Radio(RadioParams(), 2**63, 3), named("seed", str(2**63))),
    ("seed float", lambda: Radio(RadioParams(), 1.5, 3), named("seed", "1.5")),  # type: ignore[arg-type]
    ("n_agents=0", lambda: Radio(RadioParams(), 0, 0), named("n_agents", "0")),
    # airtime and PHY
    ("airtime<0 csma", lambda: Csma(airtime_s=-1e-4), named("csma.airtime_s", "-0.0001")),
    ("airtime<0 tdma", lambda: Tdma(airtime_s=-0.003), named("tdma.airtime_s", "-0.003")),
    ("airtime=0", lambda: Csma(airtime_s=0.0), named("csma.airtime_s", "0.0")),
    ("payload<0", lambda: DOT11G.airtime(-88), named("payload_bytes", "-88")),
    ("payload too big", lambda: Tdma(payload_bytes=200), named("payload_bytes", "200")),
    ("phy rate<0", lambda: Phy("x", -6e6, 20e-6, 4e-6, 16, 6, 36, 4095, 9e-6, 16e-6, 15),
     named("phy.rate", "-6000000.0")),
    ("phy preamble<0", lambda: Phy("x", 6e6, -20e-6, 4e-6, 16, 6, 36, 4095, 9e-6, 16e-6, 15),
     named("phy.preamble", "-2e-05")),
    ("phy slot=0", lambda: Phy("x", 6e6, 20e-6, 4e-6, 16, 6, 36, 4095, 0.0, 16e-6, 15),
     named("phy.slot", "0.0")),
    # CSMA
    ("cw=0", lambda: Csma(cw=0), named("csma.cw", "0")),
    ("cw<0", lambda: Csma(cw=-3), named("csma.cw", "-3")),
    ("sensing<0", lambda: Csma(sensing_range=-1.0), named("csma.sensing_range", "-1.0")),
    ("queue=0", lambda: Csma(queue_len=0), named("csma.queue_len", "0")),
    ("interference=0", lambda: Reception(interference_range=0.0),
     named("reception.interference_range", "0.0")),
    ("capture nan", lambda: Reception(capture_db=NAN), named("reception.capture_db", "nan")),
    # TDMA
    ("slot=0", lambda: Tdma(slot_s=0.0), named("tdma.slot_s", "0.0")),
    ("slot<0", lambda: Tdma(slot_s=-0.01), named("tdma.slot_s", "-0.01")),
    ("slot too short", lambda: Tdma(slot_s=0.004), named("tdma.slot_s", "0.004")),
    ("offset<0", lambda: Tdma(tx_offset_s=-0.001), named("tdma.tx_offset_s", "-0.001")),
    ("tdma queue=0", lambda: Tdma(queue_len=0), named("tdma.queue_len", "0")),
    ("schedule unknown agent", lambda: make_mac(Tdma(schedule=((0,), (1,), (7,))), 1, 3),
     named("tdma.schedule", "agent 7")),
    ("schedule negative agent", lambda: make_mac(Tdma(schedule=((0, -1), (1, 2))), 1, 3),
     named("tdma.schedule", "agent -1")),
    ("schedule leaves agent out", lambda: make_mac(Tdma(schedule=((0,), (2,))), 1, 3),
     named("tdma.schedule", "agent 1 no slot")),
    ("schedule empty", lambda: Tdma(schedule=()), named("tdma.schedule", "()")),
    ("n_slots=0", lambda: Tdma(n_slots=0), named("tdma.n_slots", "0")),
    ("mac seed<0", lambda: make_mac(Csma(), -1, 3), named("seed", "-1")),
    # shadowing and the SNR report
    ("sigma<0", lambda: Shadowing(sigma_db=-1.0), named("shadowing.sigma_db", "-1.0")),
    ("d_corr=0", lambda: Shadowing(d_corr=0.0), named("shadowing.d_corr", "0.0")),
    ("d_corr<0", lambda: Shadowing(d_corr=-20.0), named("shadowing.d_corr", "-20.0")),
    ("sigma nan", lambda: Shadowing(sigma_db=NAN), named("shadowing.sigma_db", "nan")),
    ("terms=0", lambda: Shadowing(terms=0), named("shadowing.terms", "0")),
    ("snr step=0", lambda: SnrReport(step_db=0.0), named("snr_report.step_db", "0.0")),
    ("snr max<min", lambda: SnrReport(min_db=10.0, max_db=0.0), named("snr_report.max_db", "0.0")),
]


@pytest.mark.parametrize(("make", "pattern"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_values_raise_naming_parameter_and_value(make: Callable[[], Any], pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        make()


def test_good_edge_values_are_accepted() -> None:
    """The bounds themselves are legal where the model allows them."""
    assert RadioParams(extra_loss=0.0).extra_loss == 0.0
    assert RadioParams(extra_loss=1.0).extra_loss == 1.0
    assert GilbertElliott(p_gb=1.0, p_bg=0.0).pi_bad == 1.0
    assert ChannelParams(delta=0.0).outage_coeff == 0.0
    assert EstimatorParams(alpha=1.0).alpha == 1.0
    assert EstimatorParams("snr", tau=math.inf).tau == math.inf  # never forgets
    assert EstimatorParams("ewma", delta=0.0).delta == 0.0  # only the snr kind needs delta > 0
    assert EstimatorParams("snr", report=None).report is None  # exact reports
    assert DelayModel("normal", 0.0, 0.0).max == 0.0  # no jitter: std not needed
    assert CorrelatedFading(doppler_hz=0.0).rho == 1.0
    assert Radio(RadioParams(), 0, 1).n_agents == 1
    assert Radio(RadioParams(), 2**63 - 1, 2).seed == 2**63 - 1
