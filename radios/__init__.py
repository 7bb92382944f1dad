"""Emulated radio for co-simulating mobile radio teams.

Channel model (outage, index J), per-packet loss and delay drawn from
counter-based random numbers, and outage estimators from received packets.
Imports nothing of ``cosim`` and nothing of zenoh.
"""

from radios.channel import ChannelParams, index, outage, r_star, r_x_from_zeta, shape
from radios.delay import DelayModel, preset
from radios.loss import Blackout, CorrelatedFading, GilbertElliott
from radios.radio import Fate, Radio, RadioParams

__all__ = [
    "Blackout",
    "ChannelParams",
    "CorrelatedFading",
    "DelayModel",
    "Fate",
    "GilbertElliott",
    "Radio",
    "RadioParams",
    "index",
    "outage",
    "preset",
    "r_star",
    "r_x_from_zeta",
    "shape",
]
