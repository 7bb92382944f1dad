"""The other agent processes' batches that reach a process while it joins: a bounded few,
and only authentic ones once the start says whose tags to check (:class:`EarlyBatches`)."""

from __future__ import annotations

from cosim.deploy import protocol as P
from cosim.net import auth, wire, zsession

#: while joining, before the instances are known: batches kept per process key (a new life's
#: first one, and the same sent again), and bytes kept in all; the rest is dropped (``early``)
EARLY_PER_KEY = 2
EARLY_BYTES = 4 << 20


class EarlyBatches:
    """The other processes' batches that come while this process joins, kept for its
    transport (a new life's first ones may come then; a first life's cannot: nobody runs
    before every process is ready). Until the start names the instances their tags are
    bound to, they cannot be checked: at most :data:`EARLY_PER_KEY` per process key and
    :data:`EARLY_BYTES` in all are kept, the rest dropped and counted (``early``); from
    then on (:meth:`know`) only those whose tag checks. What is dropped costs a delay at
    most: the others send their batch again once the new life's first one reaches them."""

    def __init__(self) -> None:
        self.items: list[zsession.Item] = []  #: kept, in arrival order
        self.nbytes = 0  #: bytes of the payloads kept
        self._per_key: dict[str, int] = {}
        self._channels: dict[str, auth.Channel] | None = None  # by key, once the start is known

    def add(self, item: zsession.Item, rejected: dict[str, int]) -> None:
        """Keep ``item`` (a batch on ``R/win/<p>``) if it may be used, else count it into ``rejected``."""
        key, payload = item[1], item[2]
        if self._channels is not None:
            ch = self._channels.get(key)
            if ch is None:
                wire.count(rejected, "proc")
                return
            if ch.open(payload, key) is None:
                wire.count(rejected, "mac")
                return
        elif P.proc_of_key(key) is None:
            wire.count(rejected, "proc")
            return
        n = self._per_key.get(key, 0)
        if n >= EARLY_PER_KEY or self.nbytes + len(payload) > EARLY_BYTES:
            wire.count(rejected, "early")
            return
        self._per_key[key] = n + 1
        self.nbytes += len(payload)
        self.items.append(item)

    def know(self, channels: dict[str, auth.Channel], rejected: dict[str, int]) -> None:
        """The start came: ``channels``, the tags of the other processes' batches by key;
        what was kept unchecked is checked now."""
        kept = self.take()
        self._channels = channels
        for item in kept:
            self.add(item, rejected)

    def take(self) -> list[zsession.Item]:
        """What is kept (then nothing is)."""
        kept, self.items, self.nbytes, self._per_key = self.items, [], 0, {}
        return kept
