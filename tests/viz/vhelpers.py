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
