"""Tests of `cosim`: kernel, agents, medium, configuration, CLI."""
