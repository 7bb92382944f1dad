"""Faults, bad input and soaks."""
