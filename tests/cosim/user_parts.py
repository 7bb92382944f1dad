"""User seekers and estimators for the tests of cosim.model.components: copies of the
built-in ones written as user code (their runs must equal the built-in ones bit for bit),
and broken ones (their failures must become ComponentErrors)."""

from __future__ import annotations

import math

import numpy as np

from cosim.model import esc as ES

#: the classic seeker's parameter vector (a test sets it to its run's: ``esc.*`` as resolved)
_CLASSIC = ES.EscParams().array()


def classic(x: np.ndarray, j: float, r: float, t: float, dt: float, s: float) -> np.ndarray:
    """The built-in classic seeker, as a user's step function."""
    y = x.copy()
    ES.step_row(y, j, r, s, dt, _CLASSIC)
    return y


class Classic:
    """The same, as a class."""

    def step(self, x: np.ndarray, j: float, r: float, t: float, dt: float, s: float) -> np.ndarray:
        return classic(x, j, r, t, dt, s)


class CompiledClassic:
    """The same, compiled (``jit = True``): a static step."""

    jit = True

    @staticmethod
    def step(x: np.ndarray, j: float, r: float, t: float, dt: float, s: float) -> np.ndarray:
        y = x.copy()
        ES.step_row(y, j, r, s, dt, _CLASSIC)
        return y


class Counting:
    """Received and missed beacons counted, never forgotten: the built-in ``window`` with
    a window longer than the run."""

    def initial(self) -> tuple[float, float]:
        return (0.0, 0.0)

    def update(self, state: tuple[float, float], received: int, missed: int, snr_db: float,
               t: float) -> tuple[float, float]:
        return (state[0] + received, state[1] + missed)

    def value(self, state: tuple[float, float]) -> float:
        return state[1] / (state[0] + state[1])


def raises(x: np.ndarray, j: float, r: float, t: float, dt: float, s: float) -> np.ndarray:
    if t > 0.05:
        raise ZeroDivisionError("boom")
    return x


def short(x: np.ndarray, j: float, r: float, t: float, dt: float, s: float) -> np.ndarray:
    return x[:3]


class CompiledCounting:
    """Counting, compiled (``jit = True``): a link's state (received, missed)."""

    jit = True
    width = 2
    p = np.zeros(0)

    @staticmethod
    def initial(p: np.ndarray) -> np.ndarray:
        return np.zeros(2)

    @staticmethod
    def update(x: np.ndarray, received: int, missed: int, snr_db: float, t: float, p: np.ndarray) -> np.ndarray:
        x[0] += received
        x[1] += missed
        return x

    @staticmethod
    def value(x: np.ndarray, p: np.ndarray) -> float:
        return x[1] / (x[0] + x[1])  # type: ignore[no-any-return]


class CompiledUnsure(CompiledCounting):
    """An estimate outside [0, 1], compiled."""

    @staticmethod
    def value(x: np.ndarray, p: np.ndarray) -> float:
        return 1.5


class CompiledWidthless(Counting):
    jit = True


class Lagging(Counting):
    """Counting, declaring a lag (s) given as a parameter."""

    def __init__(self, lag: float = 0.0) -> None:
        self.lag = lag


class Unsure(Counting):
    """An estimate outside [0, 1]."""

    def value(self, state: tuple[float, float]) -> float:
        return math.nan


class NoValue:
    def initial(self) -> float:
        return 0.0

    def update(self, state: float, received: int, missed: int, snr_db: float, t: float) -> float:
        return state


class CompiledShort:
    """A compiled step returning a state of the wrong length."""

    jit = True

    @staticmethod
    def step(x: np.ndarray, j: float, r: float, t: float, dt: float, s: float) -> np.ndarray:
        return x[:3].copy()


class FailsInAgent3:
    """The classic step, but the instance built fourth (agent 3's: one per agent, in id
    order) raises."""

    made = 0

    def __init__(self) -> None:
        self.agent = FailsInAgent3.made
        FailsInAgent3.made += 1

    def step(self, x: np.ndarray, j: float, r: float, t: float, dt: float, s: float) -> np.ndarray:
        if self.agent == 3 and t > 0.05:
            raise ZeroDivisionError("agent 3's step")
        return classic(x, j, r, t, dt, s)
