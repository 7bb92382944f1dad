"""SIGINT and SIGTERM on ``cosim run``: a run whose ticks are all done is written complete,
whatever signal comes while its outputs are made; user code that hangs does not make the
run deaf to them (cosim/docs/errors.md, cosim/docs/agents.md).

In process: the signal is sent by the run itself at the phase under test (``os.kill`` of
its own pid from a hook on that phase), so that it lands there on every machine, loaded
or not. In a subprocess: a controller that hangs, and says so on stdout before it does
(the readiness signal the test waits for before it sends the signal).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from cosim.cli import main
from cosim.outputs import run_folder
from cosim.outputs.run_folder import load_timeseries
from cosim.sim.kernel import Simulation

ROOT = Path(__file__).parents[2]
SIGNALS = {"SIGTERM": (signal.SIGTERM, 143), "SIGINT": (signal.SIGINT, 130)}


def _signal_then(signum: int, real: Callable[..., Any], when: Callable[..., bool] = lambda *a, **k: True,
                 after: bool = False) -> Callable[..., Any]:
    """``real`` that sends ``signum`` to this process (once, when ``when(...)``) first, or
    with ``after`` once it returned: its Python handler runs at the next bytecode, inside
    ``real``'s call (or right after it)."""
    sent: list[bool] = []

    def hooked(*args: Any, **kwargs: Any) -> Any:
        now = not sent and when(*args, **kwargs)
        if now and not after:
            sent.append(True)
            os.kill(os.getpid(), signum)
        out = real(*args, **kwargs)
        if now and after:
            sent.append(True)
            os.kill(os.getpid(), signum)
        return out

    return hooked


def _advance_to_the_end(self: Simulation, until: int) -> bool:
    return self.total_ticks == 300 and until >= 300  # the run's (0.3 s), not its warm-up's


#: phase -> (object, attribute, when, after): whose call sends the signal, first or right after it
PHASES: dict[str, tuple[Any, str, Callable[..., bool], bool]] = {
    "last-tick": (Simulation, "advance", _advance_to_the_end, True),  # the progress line at 0.30 / 0.30 s
    "result": (Simulation, "result", lambda self, *a, **k: self.total_ticks == 300, False),  # the summary
    "writing": (run_folder, "write_run", lambda *a, **k: True, False),  # its files
}


@pytest.mark.parametrize("sig", sorted(SIGNALS))
@pytest.mark.parametrize("phase", sorted(PHASES))
def test_a_signal_after_the_last_tick_keeps_the_finished_run(sig: str, phase: str, tmp_path: Path,
                                                             monkeypatch: pytest.MonkeyPatch,
                                                             capsys: pytest.CaptureFixture[str]) -> None:
    signum, _ = SIGNALS[sig]
    owner, attr, when, after = PHASES[phase]
    monkeypatch.setattr(owner, attr, _signal_then(signum, getattr(owner, attr), when, after))
    out = tmp_path / "X"
    code = main(["run", "--set", "sim.duration=0.3", "--no-figures", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "Traceback" not in err and "nothing was run" not in err
    assert f"cosim run: note: {sig} came after the last tick: the run is complete and written" in err
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is True and s["sim_time_s"] == pytest.approx(0.3)
    assert load_timeseries(out / "timeseries.npz")["t"][-1] == pytest.approx(0.3)
    assert (out / "digest.json").exists()


@pytest.mark.parametrize("sig", sorted(SIGNALS))
def test_a_signal_during_the_ticks_still_stops_the_run_incomplete(sig: str, tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    signum, code = SIGNALS[sig]
    monkeypatch.setattr(Simulation, "advance", _signal_then(signum, Simulation.advance,
                                                            lambda self, until: self.total_ticks == 600 and int(self.env.now) >= 100))
    out = tmp_path / "X"
    assert main(["run", "--set", "sim.duration=0.6", "--quiet", "--no-figures", "--out", str(out)]) == code
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and 0.1 <= s["sim_time_s"] < 0.6
    assert "Traceback" not in capsys.readouterr().err


# -- user code that hangs: real processes -----------------------------------------------------------
HANG = """
import sys
import time

def _say(word):
    sys.stdout.write(word + "\\n")
    sys.stdout.flush()

def sleep(obs):
    '''Sleeps from t = 0.05 s on, on every agent (a Python-level hang).'''
    if obs.t >= 0.05:
        _say("SLEEPING")
        time.sleep(1e6)
    return 0.0, 0.0

def stubborn(obs):
    '''Likewise, and swallows whatever interrupts it: it never gives control back.'''
    if obs.t >= 0.05:
        while True:
            try:  # the signal comes after SLEEPING: inside the try
                _say("SLEEPING")
                time.sleep(1e6)
            except BaseException:
                _say("SWALLOWED")
    return 0.0, 0.0
"""


@pytest.fixture
def hang(tmp_path: Path) -> Path:
    d = tmp_path / "mods"
    d.mkdir()
    (d / "hang.py").write_text(textwrap.dedent(HANG))
    return d


def _start(mods: Path, controller: str, out: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(mods), str(ROOT)])}
    return subprocess.Popen([sys.executable, "-m", "cosim", "run", "--quiet", "--set", "sim.duration=2",
                             "--set", f'agent.controller="hang:{controller}"', "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)


def _wait_for(p: subprocess.Popen[str], word: str) -> None:
    assert p.stdout is not None
    for line in p.stdout:  # blocks until the controller says it (or the process ends)
        if line.strip() == word:
            return
    p.wait()
    raise AssertionError(f"never said {word}: exit {p.returncode}, stderr {p.stderr.read() if p.stderr else ''}")


def _finish(p: subprocess.Popen[str]) -> tuple[int, str]:
    try:
        code = p.wait(timeout=120)  # a bound for a hang, far above the 5 s the run promises
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.stderr is not None
    return code, p.stderr.read()


def _incomplete_at_the_hang(out: Path) -> None:
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and "error" not in s
    assert s["sim_time_s"] == pytest.approx(0.05)
    assert load_timeseries(out / "timeseries.npz")["t"][-1] == pytest.approx(0.05)


@pytest.mark.parametrize("sig", sorted(SIGNALS))
def test_a_controller_hanging_on_every_agent_stops_on_the_first_signal(sig: str, hang: Path, tmp_path: Path) -> None:
    """The signal interrupts the hanging call, and no other agent's controller is called
    after it: the run ends there, written incomplete."""
    signum, want = SIGNALS[sig]
    out = tmp_path / "X"
    p = _start(hang, "sleep", out)
    _wait_for(p, "SLEEPING")
    p.send_signal(signum)
    code, err = _finish(p)
    assert code == want, err
    assert "Traceback" not in err
    _incomplete_at_the_hang(out)


def test_a_controller_that_swallows_the_signal_is_left_after_the_bound(hang: Path, tmp_path: Path) -> None:
    out = tmp_path / "X"
    p = _start(hang, "stubborn", out)
    _wait_for(p, "SLEEPING")
    p.send_signal(signal.SIGTERM)
    _wait_for(p, "SWALLOWED")
    code, err = _finish(p)
    assert code == 143, err
    line = err.strip()
    assert "\n" not in line and "Traceback" not in line, err
    assert "user code did not give control back within 5 s of SIGTERM" in line, line
    assert "(agent.controller 'hang:stubborn' of agent " in line and "at t = 0.05 s)" in line, line
    assert f"written to {out} (complete: false, no figures)" in line, line
    _incomplete_at_the_hang(out)


def test_a_second_signal_leaves_at_once_while_user_code_holds_the_run(hang: Path, tmp_path: Path) -> None:
    out = tmp_path / "X"
    p = _start(hang, "stubborn", out)
    _wait_for(p, "SLEEPING")
    p.send_signal(signal.SIGINT)
    _wait_for(p, "SWALLOWED")  # the first was handled: the second is a second
    p.send_signal(signal.SIGTERM)
    code, err = _finish(p)
    assert code == 130, err  # the first signal's code
    assert "a second signal after SIGINT, while user code still held the run" in err, err
    _incomplete_at_the_hang(out)
