"""A run's secret and the tags that authenticate its messages (HMAC-SHA256).

Every message of a run's data and control plane (a beacon record, a batch, an
aggregate, a replay chunk, a control message, a status, a state record, a result
envelope) travels as ``body + tag``: ``tag`` is the first :data:`TAG_SIZE` bytes of
HMAC-SHA256 over a *domain* and the body, under the run's MAC key
``HMAC-SHA256(secret, "cosim v2 " + run_id)``. The domain names the kind of
message, the key expression it travels on and whatever else must not be moved
(the process instance that sent it, the coordinator's session), each part
followed by a zero byte; so a real message replayed on another key, in another
run or for another sender fails the check, and the window index, inside the
body, is bound too. A receiver checks the tag before it parses anything
(:meth:`Channel.open`).

16 bytes (128 bits) of the 32: a forger's only way in is to guess, and each guess
costs one message sent, so the odds after ``k`` tries are ``k / 2**128`` (after
10**9 tries a second for a century, below 2**-66); HMAC tags truncated to half
the hash are the common choice (e.g. RFC 4868 for SHA-256 in IPsec), and a
beacon grows by 16 bytes instead of 32.

The secret is 32 random bytes (:func:`new_secret`); on disk a secret file holds
them as 64 hex digits and must be readable by its owner alone
(:func:`read_secret_file`, :func:`write_secret_file`, :func:`create_secret_file`).
"""

from __future__ import annotations

import argparse
import hashlib
import hmac
import os
import secrets
import stat
from pathlib import Path
from typing import Any

TAG_SIZE = 16  #: bytes of the tag at the end of every message
SECRET_BYTES = 32  #: bytes of a fresh secret
MIN_SECRET_BYTES = 16  #: shortest secret a file may hold
SECRET_FILE_ENV = "COSIM_SECRET_FILE"  #: names the secret file when ``--secret-file`` is not given
PREFIX = b"cosim v2 "  #: the MAC key is HMAC(secret, PREFIX + run id)


class SecretError(ValueError):
    """A secret file cannot be used (the message names the file and why)."""


def new_secret() -> bytes:
    """A fresh secret: :data:`SECRET_BYTES` random bytes."""
    return secrets.token_bytes(SECRET_BYTES)


def parse_secret(text: str, where: str) -> bytes:
    """The secret written as hex digits in ``text`` (``where`` names its source)."""
    s = text.strip()
    try:
        secret = bytes.fromhex(s)
    except ValueError:
        raise SecretError(f"{where}: a secret is hex digits (e.g. 64 of them), got {len(s)} characters "
                          f"that are not") from None
    if len(secret) < MIN_SECRET_BYTES:
        raise SecretError(f"{where}: the secret has {len(secret)} bytes, at least {MIN_SECRET_BYTES} needed")
    return secret


def read_secret_file(path: str | os.PathLike[str]) -> bytes:
    """The secret in ``path``; refused unless it is a regular file (not a symlink) that
    neither group nor others may read or write (``chmod 600``). Opened without blocking
    (a FIFO would wait for a writer before the refusal) and checked on the open descriptor."""
    p = Path(path)
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0))
    except OSError as e:
        raise SecretError(f"secret file {p}: {e.strerror or e}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise SecretError(f"secret file {p}: not a regular file")
        if st.st_mode & 0o077:
            raise SecretError(f"secret file {p} has mode {stat.S_IMODE(st.st_mode):04o}: group or others may "
                              f"read or change it; make it the owner's alone (chmod 600 {p})")
        data = os.read(fd, 4096)
    finally:
        os.close(fd)
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        raise SecretError(f"secret file {p}: not hex digits") from None
    return parse_secret(text, f"secret file {p}")


def create_secret_file(path: str | os.PathLike[str], secret: bytes) -> Path:
    """Write ``secret`` (hex) to ``path``, a new file of mode 0600 from its creation on
    (whatever the umask); never over an existing file nor through a symlink
    (``O_CREAT | O_EXCL``: :class:`FileExistsError`, a dangling symlink included)."""
    p = Path(path)
    fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o600)
    try:
        os.fchmod(fd, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(secret.hex().encode() + b"\n")
    except BaseException:
        p.unlink(missing_ok=True)  # the file this call created
        raise
    return p


def write_secret_file(path: str | os.PathLike[str], secret: bytes) -> Path:
    """Write ``secret`` (hex) to ``path``, mode 0600 from the first byte on; an
    existing file there is replaced whole (a fresh file, renamed over it)."""
    p = Path(path)
    tmp = create_secret_file(p.with_name(f".{p.name}.{secrets.token_hex(4)}.tmp"), secret)
    try:
        os.replace(tmp, p)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return p


def read_secret_fd(fd: int) -> bytes:
    """The secret (hex) read to its end from the inherited descriptor ``fd``, which is then closed."""
    chunks = []
    try:
        while True:
            b = os.read(fd, 4096)
            if not b:
                break
            chunks.append(b)
    except OSError as e:
        raise SecretError(f"secret descriptor {fd}: {e.strerror or e}") from None
    finally:
        try:
            os.close(fd)
        except OSError:
            pass
    try:
        text = b"".join(chunks).decode("ascii")
    except UnicodeDecodeError:
        raise SecretError(f"secret descriptor {fd}: not hex digits") from None
    return parse_secret(text, f"secret descriptor {fd}")


class Channel:
    """The tags of one domain (a kind of message on one key, bound to what it names);
    ``key_expr``: the key expression the domain names (None: no key)."""

    __slots__ = ("_mac", "key_expr")

    def __init__(self, key: bytes, domain: bytes, key_expr: str | None = None) -> None:
        mac = hmac.new(key, domain, hashlib.sha256)  # copied per message: the domain is hashed once
        # CPython's HMAC wraps OpenSSL's (the same copy, update, digest), whose methods skip its Python layer
        self._mac: Any = getattr(mac, "_hmac", None) or mac
        self.key_expr = key_expr

    def tag(self, body: bytes) -> bytes:
        h = self._mac.copy()
        h.update(body)
        return h.digest()[:TAG_SIZE]

    def seal(self, body: bytes) -> bytes:
        """``body`` and its tag: what goes on the wire."""
        return body + self.tag(body)

    def open(self, payload: bytes, came_on: str | None = None) -> bytes | None:
        """The body of ``payload`` if its tag checks (in constant time), else None.
        Nothing of the body is looked at before. ``came_on``: the key expression the
        payload came on, over which its tag is computed: a payload that came on another
        key than this channel's (another spelling of it included, ``status/00`` for
        ``status/0``) does not check."""
        if len(payload) < TAG_SIZE or (came_on is not None and came_on != self.key_expr):
            return None
        body = payload[:-TAG_SIZE]
        return body if hmac.compare_digest(self.tag(body), payload[-TAG_SIZE:]) else None


class RunAuth:
    """The MAC key of run ``run_id`` under ``secret``, and its channels."""

    def __init__(self, secret: bytes, run_id: str) -> None:
        if len(secret) < MIN_SECRET_BYTES:
            raise SecretError(f"a secret has at least {MIN_SECRET_BYTES} bytes, got {len(secret)}")
        self.run_id = run_id
        self._key = hmac.digest(secret, PREFIX + run_id.encode(), "sha256")

    def channel(self, kind: str, key: str, *bind: str | int) -> Channel:
        """The channel of messages of ``kind`` on key expression ``key``, bound to ``bind``."""
        parts = [kind, key, *map(str, bind)]
        if any("\0" in x for x in parts):
            raise ValueError(f"a domain part holds a zero byte: {parts!r}")
        return Channel(self._key, b"".join(x.encode() + b"\0" for x in parts), key)


def add_secret_arguments(p: argparse.ArgumentParser, *, what: str, fd: bool = False) -> None:
    """``--secret-file PATH`` (default ``$COSIM_SECRET_FILE``), and with ``fd``
    ``--secret-fd FD`` (an inherited descriptor: how a launcher hands the secret over)."""
    p.add_argument("--secret-file", metavar="PATH", default=None,
                   help=f"the run's secret file (64 hex digits, mode 600), {what}; default "
                        f"${SECRET_FILE_ENV}")
    if fd:
        p.add_argument("--secret-fd", metavar="FD", type=int, default=None,
                       help="read the secret (hex) from this inherited file descriptor instead (for launchers)")


def secret_from_args(args: argparse.Namespace) -> tuple[bytes, str | None] | None:
    """(secret, its file or None) from ``--secret-fd``, ``--secret-file`` or
    ``$COSIM_SECRET_FILE``, in that order; None if none is given."""
    fd = getattr(args, "secret_fd", None)
    if fd is not None:
        return read_secret_fd(fd), None
    path = args.secret_file or os.environ.get(SECRET_FILE_ENV) or None
    if path is None:
        return None
    return read_secret_file(path), str(path)
