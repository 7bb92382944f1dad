"""The medium's (packet, receiver) accounting (:class:`PacketCounters`), and how what
compiled code counted for it is added (:meth:`PacketCounters.settle`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from cosim.net import _csma_kernel as CK
from cosim.net._medium_kernel import CHECKS
from radios.kernels import CAUSE_NAMES


@dataclass
class PacketCounters:
    """(packet, receiver) accounting. What was delivered is not counted here: it is what
    the agents took (:func:`cosim.sim.summary.packets`, :meth:`cosim.sim.kernel.Simulation.packets`)."""

    sent: int = 0  #: pairs within the cutoff
    lost: dict[str, int] = field(default_factory=lambda: {c: 0 for c in CAUSE_NAMES[1:]})
    late: int = 0  #: arrived after its delivery time (real-time mode)
    duplicated: int = 0  #: extra copies made by duplicate faults
    rejected: dict[str, int] = field(default_factory=dict)
    #: what was not a packet of this run's senders at all (undecodable or forged
    #: payloads, forged sync and control messages): by reason, outside the balance
    foreign: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, object]:
        return {
            "sent": self.sent,
            "lost": sum(self.lost.values()),
            "lost_by_cause": dict(self.lost),
            "late": self.late,
            "duplicated": self.duplicated,
            "rejected": sum(self.rejected.values()),
            "rejected_by_reason": dict(self.rejected),
            "foreign": sum(self.foreign.values()),
            "foreign_by_reason": dict(self.foreign),
        }

    def settle(self, tally: npt.NDArray[np.int64]) -> int:
        """Add what :func:`cosim.net._csma_kernel.csma_deliver` counted in ``tally`` (its
        slots ``T_*``) and zero it; returns how many pairs the radio decided of them."""
        t = tally.tolist()
        tally[:] = 0
        self.sent += t[CK.T_SENT]
        if t[CK.T_FRAME]:
            self.rejected["frame"] = self.rejected.get("frame", 0) + t[CK.T_FRAME]
        for slot, name in ((CK.T_COLLIDED, "collided"), (CK.T_HALF_DUPLEX, "half_duplex"),
                           (CK.T_QUEUE_DROPPED, "queue_dropped"), (CK.T_EXPIRED, "expired")):
            self.lost[name] += t[slot]
        for code in range(1, len(CAUSE_NAMES)):
            if t[CK.T_CAUSE + code]:
                self.lost[CAUSE_NAMES[code]] += t[CK.T_CAUSE + code]
        for code, reason in enumerate(CHECKS, start=1):
            if t[CK.T_CHECK + code]:
                self.rejected[reason] = self.rejected.get(reason, 0) + t[CK.T_CHECK + code]
        return int(t[CK.T_DECIDED])
