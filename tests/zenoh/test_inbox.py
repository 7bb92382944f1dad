"""An agent process's inbox (cosim.deploy.inbox): the others' batches from a FIFO channel,
every other item through the callbacks' queue, read as one queue; wake-ups and keys of
more than one chunk are no items; a process's own batches (published to remote
subscribers only) never come back to it; a wait with a timeout ends, and one for ever
ends when a callback hands something over. One session, no endpoint: local puts only."""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterator
from typing import Any

import pytest

from cosim.deploy.inbox import Inbox
from cosim.net import zsession

KEYS = zsession.Keys("inbox-test")


@pytest.fixture
def session() -> Iterator[Any]:
    with zsession.open_session(zsession.SessionSpec()) as z:
        yield z


def test_batches_and_callback_items_read_as_one_queue(session: Any) -> None:
    import zenoh

    inbox = Inbox(session, KEYS, 0)
    try:
        assert inbox.empty()
        with pytest.raises(queue.Empty):
            inbox.get(timeout=0.0)  # nothing there: at once
        mine = session.declare_publisher(KEYS.win(0), allowed_destination=zenoh.Locality.REMOTE)
        mine.put(b"own")  # as a process publishes its own batches: not for itself
        session.put(KEYS.win("5/x"), b"no batch")
        session.put(KEYS.win(5), b"batch of 5")
        tag, key, payload, _ = inbox.get(timeout=10.0)
        assert (tag, key, payload) == ("win", KEYS.win(5), b"batch of 5")
        inbox.callbacks.put(("ctl", KEYS.ctl, b"control", 1.0))
        assert inbox.get(timeout=10.0) == ("ctl", KEYS.ctl, b"control", 1.0)  # through the waker
        session.put(KEYS.win(7), b"batch of 7")
        assert not inbox.empty()  # what empty() looked at is given next
        assert inbox.get_nowait()[1:3] == (KEYS.win(7), b"batch of 7")
        with pytest.raises(queue.Empty):
            inbox.get(timeout=0.05)  # the waker's wake-ups are no items: the wait ends empty
        mine.undeclare()
    finally:
        inbox.close()


def test_a_wait_for_ever_ends_when_a_callback_hands_over(session: Any) -> None:
    inbox = Inbox(session, KEYS, 3)
    got: list[zsession.Item] = []
    reader = threading.Thread(target=lambda: got.append(inbox.get()))
    try:
        reader.start()
        inbox.callbacks.put(("coord", KEYS.status("coordinator"), b"status", 2.0))
        reader.join(timeout=30.0)
        assert got == [("coord", KEYS.status("coordinator"), b"status", 2.0)]
    finally:
        inbox.close()
    assert not inbox._waker.is_alive()
