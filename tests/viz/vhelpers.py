"""Shared by the viewable-output tests."""

from __future__ import annotations

#: the paper's scenario for 1 s (101 samples) with agent 9 crashing at 0.3 s and restarting at 0.6 s
CRASH = """
[sim]
duration = 1.0

[[faults]]
kind = "crash"
agent = 9
start = 0.3
restart = 0.6
"""

#: five drones (``3d`` bodies) at five altitudes for 1 s (101 samples): a team in space
SPACE = """
[scenario]
name = "custom"
dimensions = 3
positions = [[0.0, 0.0, 30.0], [40.0, 0.0, 36.0], [0.0, 40.0, 42.0], [40.0, 40.0, 33.0], [20.0, 70.0, 39.0]]

[agent]
dynamics = "3d"

[esc]
j_source = "packets"

[sim]
duration = 1.0
"""
