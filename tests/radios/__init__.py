"""Tests of `radios`, the emulated radio (they may look inside its private modules)."""
