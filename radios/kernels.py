"""The radio's compiled building blocks that other packages may call, also from
their own compiled code (numba): the project's :func:`jit` decorator (under a cache
stamp that covers their sources too once they call :func:`share_cache`; what a first
call compiles, :func:`pending`; the time spent and progress, :func:`compiling`), the
per-pair decision (with the loss models with memory: :func:`decide_link`), the loss causes, the
sequence numbers per life (EPOCH), the outage
observer of one link with its estimators (:mod:`radios.observer` and
:mod:`radios.estimators` are their Python face), and the csma MAC's offers, advance and
reception on its state (:func:`csma_offer`, :func:`csma_advance`, :func:`mac_receive`:
:class:`radios.mac.CsmaMac` is their Python face, ``kernel_args`` and ``reception_args``
their arguments).

Everything else in ``radios._*`` is private to this package.
"""

from radios._csma_store import csma_advance, csma_offer
from radios._est_kernel import (
    EPOCH,
    EXT_FRESH,
    EXT_MISSED,
    EXT_RECEIVED,
    EXT_SNR,
    EXT_T,
    ROW,
    TAU,
    Kind,
    censored_mle,
    est_reset,
    est_update,
    est_value,
    external_taken,
    observe_packet,
    observe_packet_snr,
    observe_silence,
    report_bin_db,
    truncated_mean,
)
from radios._jit import (
    HAVE_NUMBA,
    CompileProgress,
    compile_seconds,
    compiling,
    jit,
    jit_inline,
    pending,
    share_cache,
)
from radios._kernels import CAUSE_NAMES, DELIVERED, decide_link, decide_pair, quantise_db, snr_link
from radios._mac_kernel import send_jitter_ns
from radios._rx_kernel import receive as mac_receive

__all__ = [
    "CAUSE_NAMES",
    "DELIVERED",
    "EPOCH",
    "EXT_FRESH",
    "EXT_MISSED",
    "EXT_RECEIVED",
    "EXT_SNR",
    "EXT_T",
    "HAVE_NUMBA",
    "ROW",
    "TAU",
    "CompileProgress",
    "Kind",
    "censored_mle",
    "compile_seconds",
    "compiling",
    "csma_advance",
    "csma_offer",
    "decide_link",
    "decide_pair",
    "est_reset",
    "est_update",
    "est_value",
    "external_taken",
    "jit",
    "jit_inline",
    "mac_receive",
    "observe_packet",
    "observe_packet_snr",
    "observe_silence",
    "pending",
    "quantise_db",
    "report_bin_db",
    "send_jitter_ns",
    "share_cache",
    "snr_link",
    "truncated_mean",
]
