"""Packet-level co-simulation of distributed extremum seeking and cooperative control.

The kernel (SimPy), agents, control law and extremum seeker, transports
(in-process and eclipse-zenoh), deployment, experiment runner and CLI. The
radio it talks through lives in the separate package :mod:`radios`.
"""

__version__ = "0.1.0"
