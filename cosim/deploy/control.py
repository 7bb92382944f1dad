"""What an agent process takes of its coordinator: the control messages it may act on
(:class:`ControlReader`), and proof that the coordinator went away (:func:`coordinator_gone`)."""

from __future__ import annotations

from typing import Any

from cosim.deploy import protocol as P
from cosim.net import auth, wire, zsession


def coordinator_gone(session: Any, keys: zsession.Keys, item: zsession.Item, rejected: dict[str, int]) -> bool:
    """Whether ``item`` (from the queue) says that the coordinator went away: its liveliness
    token went, and zenoh finds no token left on its key (:func:`cosim.deploy.protocol.token_gone`:
    anyone may declare and undeclare a token there, only the coordinator's session ending
    takes its own away). A refuted or unanswered hint is counted into ``rejected``; then the
    coordinator's silence (``timeout_s`` without an authentic status) is what ends the run."""
    tag, key, payload, _ = item
    return tag == "live" and key == keys.alive("coordinator") and payload == b"-" \
        and P.token_gone(session, key, rejected)


class ControlReader:
    """The coordinator's control messages (on ``cosim/<run>/ctl``) that this process
    may act on: the tag checks, the fields are those of the type, and once the
    process has taken its start, the message is of that coordinator's session with a
    count above the last one taken (a replay, even of a real message, is dropped as
    ``seq``). Whatever fails is counted by reason into :attr:`rejected`."""

    def __init__(self, ch: auth.Channel, rejected: dict[str, int]) -> None:
        self.ch = ch
        self.rejected = rejected
        self.session: str | None = None  #: the coordinator's, from the start taken
        self.seq = -1  #: count of the last message taken

    def adopt(self, start: dict[str, Any]) -> None:
        """Take the session (and count) of the coordinator whose ``start`` this process follows."""
        self.session, self.seq = start["session"], start["seq"]

    def read(self, payload: bytes) -> dict[str, Any] | None:
        """The message, or None (counted)."""
        msg = P.open_msg(self.ch, payload, P.CTL_TYPES, self.rejected)
        if msg is None or self.session is None:
            return msg
        if msg["session"] != self.session or msg["seq"] <= self.seq:
            wire.count(self.rejected, "seq")
            return None
        self.seq = msg["seq"]
        return msg
