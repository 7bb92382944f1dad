"""Real-time pacing in one process (``cosim run --realtime``): the pacer's arithmetic on a
fake clock, and a paced run that equals the unpaced one bit for bit."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from cosim.sim.pacing import CALIBRATION_S, Pacer


class FakeClock:
    """A wall clock that moves only when slept on or told to (s)."""

    def __init__(self) -> None:
        self.t = 100.0
        self.slept = 0.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.slept += s
        self.t += s


def paced(cost_per_tick_s: float, factor: float = 1.0, ticks: int = 1000, dt: float = 1e-3,
          on_slow=None) -> tuple[Pacer, FakeClock]:  # type: ignore[no-untyped-def]
    clock = FakeClock()
    p = Pacer(dt, factor, clock=clock, sleep=clock.sleep, on_slow=on_slow)
    k = 0
    while k < ticks:
        p.before(k)
        end = min(k + p.chunk, ticks)
        clock.t += (end - k) * cost_per_tick_s  # the ticks take this long to compute
        p.after(k, end)
        k = end
    return p, clock


def test_a_fast_run_is_held_to_the_wall_clock_and_misses_nothing() -> None:
    p, clock = paced(cost_per_tick_s=1e-4)  # 10 times faster than real time
    assert p.missed_ticks == 0 and p.ticks == 1000
    assert p.max_lag_s <= 1e-3  # never more than a tick behind
    # 1 s of ticks took 1 s of wall clock: 0.1 s computing, the rest waited
    assert p.elapsed_s == pytest.approx(1.0, abs=p.chunk * 1e-3)
    assert clock.slept == pytest.approx(p.elapsed_s - p.busy_s, rel=1e-9)
    assert p.unpaced_rtf() == pytest.approx(10.0)


@pytest.mark.parametrize("factor", [0.5, 2.0, 10.0])
def test_the_factor_scales_the_wall_time(factor: float) -> None:
    p, _ = paced(cost_per_tick_s=1e-5, factor=factor)
    assert p.missed_ticks == 0
    assert p.elapsed_s == pytest.approx(1.0 / factor, abs=p.chunk * 1e-3 / factor)


def test_a_slow_run_counts_its_missed_ticks_and_its_lag_and_warns_once() -> None:
    warned: list[float] = []
    p, _ = paced(cost_per_tick_s=2e-3, on_slow=warned.append)  # half real time
    # every tick after the first granule starts more than a tick late
    assert p.missed_ticks >= 990
    assert p.max_lag_s == pytest.approx(1.0, rel=0.02)  # 2 s of work for 1 s: 1 s behind at the end
    assert warned == [pytest.approx(0.5)]  # once, with the unpaced speed


def test_a_run_that_keeps_up_is_not_warned() -> None:
    warned: list[float] = []
    p, _ = paced(cost_per_tick_s=1e-4, ticks=5000, on_slow=warned.append)
    assert p.busy_s >= CALIBRATION_S and warned == []


@pytest.mark.parametrize("factor", [0.0, -1.0, math.inf, math.nan])
def test_a_bad_factor_is_refused(factor: float) -> None:
    with pytest.raises(ValueError, match="factor"):
        Pacer(1e-3, factor)


class SpinClock(FakeClock):
    """A fake clock whose sleep wakes ``late`` s after it was asked to, and whose yield
    takes ``step`` s."""

    def __init__(self, late: float, step: float = 1e-5) -> None:
        super().__init__()
        self.late, self.step, self.yields = late, step, 0

    def sleep(self, s: float) -> None:
        super().sleep(s + self.late)

    def yield_(self) -> None:
        self.yields += 1
        self.t += self.step


@pytest.mark.parametrize("late", [0.0, 1e-4, 1.5e-3])
def test_a_wait_sleeps_short_of_its_deadline_then_yields_until_it_is_due(late: float) -> None:
    c = SpinClock(late)
    p = Pacer(1e-3, clock=c, sleep=c.sleep, spin_s=2e-3, yield_=c.yield_)
    p.wait_until(c.t + 0.010)
    assert c.slept == pytest.approx(0.008 + late)  # asleep until 2 ms before, however late it woke
    assert c.t == pytest.approx(100.010, abs=c.step)  # due, give or take one yield
    assert c.t >= 100.010 and c.yields == pytest.approx((0.002 - late) / c.step, abs=1)
    before = (c.t, c.slept, c.yields)
    p.wait_until(c.t - 0.001)  # already past: returns at once
    p.wait_until(c.t + 0.001)  # nearer than spin_s: no sleep, yields alone
    assert c.slept == before[1] and c.t == pytest.approx(before[0] + 0.001, abs=c.step)


def test_without_a_spin_a_wait_is_one_sleep() -> None:
    c = SpinClock(late=0.0)
    p = Pacer(1e-3, clock=c, sleep=c.sleep, yield_=c.yield_)  # spin_s = 0: the default
    p.wait_until(c.t + 0.010)
    assert c.slept == pytest.approx(0.010) and c.yields == 0


def test_a_paced_run_is_the_unpaced_run(tmp_path: Path) -> None:
    sets = ["--set", "sim.duration=0.3", "--set", "esc.j_source=packets", "--quiet", "--no-figures"]
    assert main(["run", *sets, "--out", str(tmp_path / "free")]) == 0
    assert main(["run", *sets, "--realtime", "4", "--out", str(tmp_path / "paced")]) == 0
    free = json.loads((tmp_path / "free" / "summary.json").read_text())
    pace = json.loads((tmp_path / "paced" / "summary.json").read_text())
    rt = pace.pop("realtime")
    assert "realtime" not in free
    assert rt["factor"] == 4.0 and rt["ticks"] == 299  # the first tick is not paced
    # it waited for the wall clock: no chunk starts before it is due, so the last one
    # (from tick 1 + n chunk) starts n chunk dt / 4 after the first (what a wait guarantees,
    # however fast the machine computes)
    chunk = Pacer(1e-3, 4.0).chunk
    assert pace["wall_time_s"] >= (298 // chunk) * chunk * 1e-3 / 4
    for k in ("wall_time_s", "rtf", "compile_s"):
        free.pop(k), pace.pop(k)
    assert free == pace
    with np.load(tmp_path / "free" / "timeseries.npz") as a, np.load(tmp_path / "paced" / "timeseries.npz") as b:
        assert sorted(a.files) == sorted(b.files)
        for k in a.files:
            assert np.array_equal(a[k], b[k], equal_nan=True), k
