"""Tests of the project (a package, so that helper modules import by name)."""
