"""Emulated radio for co-simulating mobile radio teams.

Channel model (outage, index J), per-packet loss and delay drawn from
counter-based random numbers, log-normal shadowing, the received SNR, medium
access with finite airtime (CSMA, TDMA; see MAC.md), reception by outage or by SINR
against log-distance path loss and a noise floor, and outage estimators from
received packets.
Imports nothing of the packages built on it and nothing of zenoh.
"""

from radios.airtime import DOT11G, DOT154, Phy
from radios.channel import ChannelParams, index, outage, r_star, r_x_from_zeta, shape
from radios.delay import DelayModel, preset
from radios.loss import Blackout, CorrelatedFading, GilbertElliott
from radios.mac import Csma, Ideal, Reception, Sinr, Tdma, Transmissions, make_mac
from radios.propagation import Propagation
from radios.radio import Fate, Radio, RadioParams, SnrReport
from radios.shadowing import ShadowField, Shadowing

__all__ = [
    "DOT11G",
    "DOT154",
    "Blackout",
    "ChannelParams",
    "CorrelatedFading",
    "Csma",
    "DelayModel",
    "Fate",
    "GilbertElliott",
    "Ideal",
    "Phy",
    "Propagation",
    "Radio",
    "RadioParams",
    "Reception",
    "ShadowField",
    "Shadowing",
    "Sinr",
    "SnrReport",
    "Tdma",
    "Transmissions",
    "index",
    "make_mac",
    "outage",
    "preset",
    "r_star",
    "r_x_from_zeta",
    "shape",
]
