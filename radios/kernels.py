"""The radio's compiled building blocks that other packages may call, also from
their own compiled code (numba): the project's :func:`jit` decorator, the
per-pair decision, the loss causes, the sequence-number epoch, and the outage
observer of one link (:mod:`radios.observer` is its Python face).

Everything else in ``radios._*`` is private to this package.
"""

from radios._est_kernel import (
    EPOCH,
    ROW,
    est_value,
    observe_packet,
    observe_silence,
)
from radios._jit import HAVE_NUMBA, jit
from radios._kernels import CAUSE_NAMES, DELIVERED, FAULT, decide_pair

__all__ = [
    "CAUSE_NAMES",
    "DELIVERED",
    "EPOCH",
    "FAULT",
    "HAVE_NUMBA",
    "ROW",
    "decide_pair",
    "est_value",
    "jit",
    "observe_packet",
    "observe_silence",
]
