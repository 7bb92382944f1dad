"""Received power and noise floor: log-distance path loss against thermal noise.

The propagation of ns-3's default YANS channel (``LogDistancePropagationLossModel``:
exponent 3, 46.6777 dB at 1 m; ``WifiPhy`` TxPowerStart/End 16.0206 dBm; noise figure
7 dB over the channel's width, thermal noise ``k T B`` with ns-3's Boltzmann constant
1.3803e-23 J/K at 290 K). Shadowing and fading multiply the received power
(:class:`radios.mac.Sinr`); this module has the mean. Units: dBm, dB, m, Hz, K.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from radios import _validate as v

#: Boltzmann's constant as ns-3 has it (``src/wifi/model/interference-helper.cc``), J/K
BOLTZMANN = 1.3803e-23


@dataclass(frozen=True)
class Propagation:
    """Log-distance path loss and the receiver's noise floor.

    ``rx_power_dbm(d) = tx_power_dbm - ref_loss_db - 10 exponent log10(d / ref_distance_m)``
    (no gain above the transmit power: distances below ``ref_distance_m`` lose
    ``ref_loss_db``, as ns-3's model does); ``noise_floor_dbm = 10 log10(k temperature_k
    bandwidth_hz / 1 mW) + noise_figure_db`` (-93.97 dBm over 20 MHz with the defaults).
    """

    tx_power_dbm: float = 16.0206  #: transmit power, dBm (ns-3's default: 40 mW)
    ref_loss_db: float = 46.6777  #: loss at the reference distance, dB (Friis at 1 m, 5.15 GHz)
    exponent: float = 3.0  #: path-loss exponent
    ref_distance_m: float = 1.0  #: reference distance, m
    noise_figure_db: float = 7.0  #: receiver noise figure, dB
    bandwidth_hz: float = 20e6  #: channel width, Hz (802.11g: 20 MHz; 802.11p: 10 MHz)
    temperature_k: float = 290.0  #: noise temperature, K

    def __post_init__(self) -> None:
        v.finite("propagation.tx_power_dbm", self.tx_power_dbm)
        v.finite("propagation.ref_loss_db", self.ref_loss_db)
        v.positive("propagation.exponent", self.exponent)
        v.positive("propagation.ref_distance_m", self.ref_distance_m)
        v.non_negative("propagation.noise_figure_db", self.noise_figure_db)
        v.positive("propagation.bandwidth_hz", self.bandwidth_hz)
        v.positive("propagation.temperature_k", self.temperature_k)

    @property
    def noise_floor_dbm(self) -> float:
        """Thermal noise over the bandwidth plus the noise figure, dBm."""
        return 10.0 * math.log10(BOLTZMANN * self.temperature_k * self.bandwidth_hz * 1e3) + self.noise_figure_db

    @property
    def ref_power_dbm(self) -> float:
        """Received power at the reference distance, dBm."""
        return self.tx_power_dbm - self.ref_loss_db

    def rx_power_dbm(self, d: float) -> float:
        """Mean received power at ``d`` m, dBm."""
        r = max(float(d), self.ref_distance_m)
        return self.ref_power_dbm - 10.0 * self.exponent * math.log10(r / self.ref_distance_m)

    def snr_db(self, d: float) -> float:
        """Mean SNR at ``d`` m, dB."""
        return self.rx_power_dbm(d) - self.noise_floor_dbm

    def range_m(self, p_dbm: float) -> float:
        """The distance at which the mean received power falls to ``p_dbm``, m (at least
        ``ref_distance_m``): ns-3's preamble detection range for -82 dBm, 51.5 m."""
        return self.ref_distance_m * 10.0 ** (max(self.ref_power_dbm - p_dbm, 0.0) / (10.0 * self.exponent))
