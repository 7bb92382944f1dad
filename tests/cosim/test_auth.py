"""The run's secret on disk and on the command line, and the tags' domains."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.net import auth


def test_a_secret_file_is_written_for_its_owner_alone_and_read_back(tmp_path: Path) -> None:
    s = auth.new_secret()
    assert len(s) == auth.SECRET_BYTES
    f = auth.write_secret_file(tmp_path / "secret", s)
    assert f.stat().st_mode & 0o777 == 0o600
    assert auth.read_secret_file(f) == s
    s2 = auth.new_secret()
    auth.write_secret_file(f, s2)  # replaced whole, still the owner's alone
    assert auth.read_secret_file(f) == s2 != s and f.stat().st_mode & 0o777 == 0o600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["secret"]  # no temporary file left


@pytest.mark.parametrize("mode", [0o640, 0o604, 0o620, 0o602, 0o644])
def test_a_secret_file_others_may_read_or_change_is_refused(tmp_path: Path, mode: int) -> None:
    f = auth.write_secret_file(tmp_path / "secret", auth.new_secret())
    f.chmod(mode)
    with pytest.raises(auth.SecretError, match=f"mode {mode:04o}.*chmod 600"):
        auth.read_secret_file(f)


@pytest.mark.parametrize(("text", "match"), [("xyz", "hex digits"), ("ab" * 16 + "\n", None),
                                              ("ab" * 7, "at least 16"), ("", "at least 16")])
def test_what_a_secret_file_must_hold(tmp_path: Path, text: str, match: str | None) -> None:
    f = tmp_path / "secret"
    f.write_text(text)
    f.chmod(0o600)
    if match is None:
        assert auth.read_secret_file(f) == bytes.fromhex("ab" * 16)
    else:
        with pytest.raises(auth.SecretError, match=match):
            auth.read_secret_file(f)


def test_a_secret_file_must_be_a_regular_file(tmp_path: Path) -> None:
    with pytest.raises(auth.SecretError, match="not a regular file"):
        auth.read_secret_file(tmp_path)
    with pytest.raises(auth.SecretError, match="No such file"):
        auth.read_secret_file(tmp_path / "missing")


def test_a_fifo_as_the_secret_file_is_refused_at_once(tmp_path: Path) -> None:
    """A FIFO with no writer: opening it the ordinary way waits for one forever; it is refused
    as not a regular file, exit 2, one line (the subprocess's timeout is the hang's bound)."""
    fifo = tmp_path / "f"
    os.mkfifo(fifo, 0o600)
    r = _cosim("agent", "--agents", "0-4", "--run-id", "x", "--secret-file", str(fifo))
    assert r.returncode == 2 and r.stderr.strip() == f"cosim agent: secret file {fifo}: not a regular file", r.stderr
    with pytest.raises(auth.SecretError, match="not a regular file"):
        auth.read_secret_file(fifo)  # in this process too (reached only once the command above did not hang)


def test_a_secret_read_from_an_inherited_descriptor(tmp_path: Path) -> None:
    r, w = os.pipe()
    os.write(w, b"cd" * 32)
    os.close(w)
    assert auth.read_secret_fd(r) == bytes.fromhex("cd" * 32)
    with pytest.raises(OSError):
        os.fstat(r)  # read once, then closed


def test_tags_are_bound_to_the_secret_run_kind_key_and_what_is_bound() -> None:
    s = bytes(range(32))
    ch = auth.RunAuth(s, "r1").channel("batch", "cosim/r1/win/0", "ab")
    body = b"body"
    tag = ch.tag(body)
    assert len(tag) == auth.TAG_SIZE == 16 and ch.open(ch.seal(body)) == body
    others = [auth.RunAuth(s, "r2").channel("batch", "cosim/r1/win/0", "ab"),
              auth.RunAuth(bytes(32), "r1").channel("batch", "cosim/r1/win/0", "ab"),
              auth.RunAuth(s, "r1").channel("sync", "cosim/r1/win/0", "ab"),
              auth.RunAuth(s, "r1").channel("batch", "cosim/r1/win/5", "ab"),
              auth.RunAuth(s, "r1").channel("batch", "cosim/r1/win/0", "cd"),
              auth.RunAuth(s, "r1").channel("batch", "cosim/r1/win/0")]
    assert all(o.tag(body) != tag for o in others)
    with pytest.raises(ValueError, match="zero byte"):  # parts cannot run into each other
        auth.RunAuth(s, "r1").channel("batch", "cosim/r1/win/0\0ab")
    assert ch.open(b"short") is None and ch.open(b"") is None
    # the tag covers the key: one that came on another key (another spelling of it too) does not check
    assert ch.open(ch.seal(body), "cosim/r1/win/0") == body
    assert ch.open(ch.seal(body), "cosim/r1/win/00") is None and ch.open(ch.seal(body), "cosim/r1/win/5") is None
    with pytest.raises(auth.SecretError):
        auth.RunAuth(b"short", "r1")


def _cosim(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "cosim", *args], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "COSIM_SECRET_FILE": "", "COLUMNS": "1000", **(env or {})}, stdin=subprocess.DEVNULL)


def test_the_commands_refuse_a_missing_or_unsafe_secret(tmp_path: Path) -> None:
    r = _cosim("agent", "--agents", "0-4", "--run-id", "x")
    assert r.returncode == 2 and "no secret" in r.stderr and "--secret-file" in r.stderr, r.stderr
    f = auth.write_secret_file(tmp_path / "s", auth.new_secret())
    f.chmod(0o644)
    for cmd in (["agent", "--agents", "0-4", "--run-id", "x"], ["watch", "x", "--once"],
                ["coordinator", "--run-id", "x", "--out", str(tmp_path / "out")]):
        for how in ("flag", "env"):
            r = _cosim(*cmd, *(["--secret-file", str(f)] if how == "flag" else []),
                       env={"COSIM_SECRET_FILE": str(f)} if how == "env" else None)
            assert r.returncode == 2 and "chmod 600" in r.stderr and str(f) in " ".join(r.stderr.split()), \
                (cmd, how, r.stderr)
