"""Real-time pacing of a deployment's windows (:class:`cosim.deploy.realtime.WindowPacer`)
on a fake clock: windows start on the absolute schedule, the exchange is hidden in the
slack, a late window is caught up, and a process too slow for real time is judged so."""

from __future__ import annotations

from cosim.deploy.realtime import WindowPacer
from cosim.sim.pacing import CALIBRATION_S, HEADROOM

DT, W = 1e-3, 10  # s per tick, ticks per window


class Clock:
    def __init__(self) -> None:
        self.t = 50.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.t += s


def run(compute_s: float, exchange_s: float, windows: int = 300, stall: dict[int, float] | None = None,
        t0_ahead: float = 0.2) -> tuple[WindowPacer, Clock, list[float]]:
    """``windows`` windows of ``W`` ticks: each computes for ``compute_s`` and exchanges for
    ``exchange_s`` (s of wall time); ``stall``: extra seconds in some windows' exchange.
    Returns the pacer, the clock and each window's start lateness (s)."""
    c = Clock()
    p = WindowPacer(DT, 1.0, c.t + t0_ahead, clock=c, sleep=c.sleep)
    late = []
    for w in range(windows):
        start, end = w * W, (w + 1) * W
        p.begin(start)
        late.append(c.t - (50.0 + t0_ahead + start * DT))
        c.t += compute_s
        p.computed(start, end)
        c.t += exchange_s + (stall or {}).get(w, 0.0)
        p.worked(start, end)
    return p, c, late


def test_windows_that_fit_start_on_time_whatever_the_exchange() -> None:
    # 2 ms of ticks and 7 ms of exchange in a 10 ms window: every window starts when due
    p, _, late = run(0.002, 0.007)
    assert p.pacer.missed_ticks == 0 and max(late) <= 1e-9 and p.pacer.max_lag_s <= 1e-9
    assert abs(p.pace_s - (0.2 + 299 * 0.001)) < 1e-9  # start-up margin, then 1 ms of slack a window
    assert p.slow is not None and abs(p.slow - 0.010 / 0.009) < 1e-9  # judged under 1.5 x: warned
    p, _, late = run(0.002, 0.003)  # 5 ms of work: 2 x real time, not warned
    assert p.pacer.missed_ticks == 0 and p.slow is None and abs(p.unpaced_rtf() - 2.0) < 1e-9


def test_a_stalled_window_is_caught_up_and_counted() -> None:
    # one exchange stalls 50 ms; windows take 4 ms: the lag is made up at 6 ms a window
    p, _, late = run(0.002, 0.002, stall={100: 0.05})
    assert abs(max(late) - 0.044) < 1e-9  # window 101 starts 54 - 10 = 44 ms late
    caught = next(w for w in range(101, 300) if late[w] <= 1e-9)
    assert caught == 101 + 8  # 44 ms at 6 ms a window: 8 windows
    assert p.pacer.missed_ticks > 0 and p.pacer.max_lag_s >= 0.044 - 1e-9
    assert all(v <= 1e-9 for v in late[caught:])


def test_too_slow_for_real_time_is_judged_once_calibrated() -> None:
    # 12 ms of work per 10 ms window: unpaced 0.83 x, under the headroom
    p, _, late = run(0.006, 0.006)
    assert p.slow is not None and p.slow < HEADROOM
    assert p.work_s >= CALIBRATION_S
    assert late[-1] > 0.5  # it falls behind, 2 ms a window
    assert p.stats()["slow"] == p.slow and p.stats()["missed_ticks"] == p.pacer.missed_ticks


def test_the_warm_up_puts_until_its_end_then_stops() -> None:
    from cosim.deploy.realtime import WARM_BYTES, WARM_EVERY_S, warm_path

    c = Clock()
    sent: list[tuple[str, int, float]] = []

    class Session:
        def put(self, key: str, payload: bytes) -> None:
            sent.append((key, len(payload), c.t))

    n = warm_path(Session(), "cosim/r/warm/0", c.t + 0.165, clock=c, sleep=c.sleep)
    assert n == len(sent) == 17  # at 0, 10, ..., 160 ms
    assert all(k == "cosim/r/warm/0" and size == WARM_BYTES > 3072 for k, size, _ in sent)  # above zenoh's SHM threshold
    assert [round(t - 50.0, 6) for _, _, t in sent] == [round(i * WARM_EVERY_S, 6) for i in range(17)]
    assert c.t == 50.165  # it returns at the end, not a period later
    assert warm_path(Session(), "k", c.t - 1.0, clock=c, sleep=c.sleep) == 0  # already past: nothing


def test_a_realtime_priority_is_refused_without_realtime_or_out_of_range() -> None:
    import pytest

    from cosim.config import ConfigError
    from cosim.deploy.realtime import check_priority

    check_priority(None, None)  # not asked for: nothing to check
    with pytest.raises(ConfigError, match=r"--realtime-priority 10: only with --realtime"):
        check_priority(10, None)
    for bad in (0, 100, -3):
        with pytest.raises(ConfigError, match=rf"--realtime-priority {bad}: a SCHED_FIFO priority is 1 to 99"):
            check_priority(bad, 1.0)


def test_cosim_deploy_refuses_a_priority_without_realtime_before_it_starts(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    from cosim.cli import main

    out = tmp_path / "out"
    assert main(["deploy", "--realtime-priority", "5", "--quiet", "--out", str(out)]) == 2
    assert "--realtime-priority 5: only with --realtime" in capsys.readouterr().err
    assert not out.exists()  # nothing started, nothing written
