"""The loss models with memory, compiled: Gilbert-Elliott bursts bit for bit the numpy
chain they replace in any query order, and every model (blackouts, bursts, Clarke
fading) decided inside a compiled loop of the caller's (``decide_link`` with
``Radio.link_args``, the one-pass path of ``cosim``) and in any process, with the
fates ``Radio.decide`` gives."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from dataclasses import replace
from pathlib import Path
from typing import Any

import numba
import numpy as np
import numpy.typing as npt
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from radios import Blackout, CorrelatedFading, DelayModel, GilbertElliott, Radio, RadioParams, rng
from radios import _kernels as K
from radios.loss import BurstChain, _LinkChain
from radios.rng import Stream


class NumpyBurstChain(_LinkChain):
    """The Gilbert-Elliott chain as it was before it was compiled, verbatim: numpy
    draws per call, a link's state advanced by ``_LinkChain.state_at``."""

    def __init__(self, n_agents: int, seed: int, model: GilbertElliott) -> None:
        super().__init__(n_agents, seed, 0.0)
        self.model = model

    def _first(self, sender: int, receivers: npt.NDArray[np.int64]) -> npt.NDArray[np.generic]:
        u = rng.uniform(self.seed, sender, receivers, 0, Stream.BURST)
        return (u < self.model.pi_bad).astype(np.float64)

    def _step(self, sender: int, receivers: npt.NDArray[np.int64], seq: Any,
              prev: npt.NDArray[np.generic]) -> npt.NDArray[np.generic]:
        u = rng.uniform(self.seed, sender, receivers, seq, Stream.BURST)
        bad = prev.astype(bool)
        return np.where(bad, u >= self.model.p_bg, u < self.model.p_gb).astype(np.float64)

    def lost(self, sender: int, receivers: npt.NDArray[np.int64], seq: int) -> npt.NDArray[np.bool_]:
        bad = self.state_at(sender, receivers, seq).astype(bool)
        u = rng.uniform(self.seed, sender, receivers, seq, Stream.BURST_LOSS)
        return np.asarray(u < np.where(bad, self.model.loss_bad, self.model.loss_good))


PROB = st.floats(0.0, 1.0)


@settings(max_examples=60, deadline=None)
@given(
    p_gb=PROB, p_bg=PROB, loss_good=PROB, loss_bad=PROB,
    seed=st.integers(0, 2**62),
    n_agents=st.integers(2, 5),
    queries=st.lists(st.tuples(st.integers(0, 4), st.integers(0, 120), st.integers(1, 2**5 - 1)),
                     min_size=1, max_size=40),
)
def test_compiled_burst_chain_is_the_numpy_chain(
    p_gb: float, p_bg: float, loss_good: float, loss_bad: float, seed: int, n_agents: int,
    queries: list[tuple[int, int, int]],
) -> None:
    """Any parameters, seed and team; packets asked in any order, with gaps, going
    back and asked again, for any subset of the receivers: the compiled chain
    (``BurstChain`` and the radio's own, through ``Radio.decide``) loses exactly the
    packets the numpy chain loses when evaluated in order, and so does the numpy chain
    asked in the same order."""
    assume(p_gb + p_bg > 0.0)
    ge = GilbertElliott(p_gb, p_bg, loss_good, loss_bad)
    n_seq = 121
    ref = NumpyBurstChain(n_agents, seed, ge)
    everyone = np.arange(n_agents, dtype=np.int64)
    want = {s: np.array([ref.lost(s, everyone, q) for q in range(n_seq)]) for s in range(n_agents)}

    compiled = BurstChain(n_agents, seed, ge)
    radio = Radio(RadioParams(outage="none", burst=ge), seed, n_agents)
    again = NumpyBurstChain(n_agents, seed, ge)
    for s, q, mask in queries:
        s %= n_agents
        rx = np.array([r for r in range(n_agents) if r != s and mask >> r & 1], dtype=np.int64)
        if rx.size == 0:
            continue
        expect = want[s][q, rx]
        assert np.array_equal(compiled.lost(s, rx, q), expect)
        assert np.array_equal(radio.decide(s, q, 0.0, rx, np.ones(rx.size)).cause == K.BURST, expect)
        assert np.array_equal(again.lost(s, rx, q), expect)


# ------------------------------------------------------------------ one compiled pass


@numba.njit  # not cached: a test module's cache would outlive its module name
def one_pass(rows: np.ndarray, dist: np.ndarray, prefix: np.ndarray, outage_c: float, nu_p: float,
             use_outage: bool, p_extra: float, delay_code: int, dp: np.ndarray, fifo: bool,
             last_arrival: np.ndarray, mem: Any, cause: np.ndarray, arrival: np.ndarray) -> None:
    """A caller's own compiled loop over beacons and receivers, as ``cosim``'s
    ``_medium_kernel.fates``: every pair decided by ``decide_link`` with the radio's
    ``link_args``."""
    n = dist.shape[1]
    k = 0
    for b in range(rows.shape[0]):
        s = np.int64(rows[b, 0])
        for r in range(n):
            if r == s:
                continue
            cause[k], arrival[k] = K.decide_link(prefix, s, np.int64(rows[b, 1]), rows[b, 3], r, dist[b, r], 0,
                                                 outage_c, nu_p, use_outage, p_extra, delay_code, dp, fifo,
                                                 last_arrival, mem)
            k += 1


MEMORY: dict[str, RadioParams] = {
    "memoryless": RadioParams(extra_loss=0.1, delay=DelayModel("uniform", 1e-3, 2e-2)),
    "bursts": RadioParams(burst=GilbertElliott(0.1, 0.3, 0.02, 0.9), delay=DelayModel("uniform", 1e-3, 2e-2)),
    "clarke": RadioParams(outage="correlated", fading=CorrelatedFading(8.0, model="clarke"), extra_loss=0.05),
    "everything": RadioParams(
        outage="correlated", fading=CorrelatedFading(20.0, model="clarke"),
        burst=GilbertElliott.with_mean_loss(0.2, 3.0), extra_loss=0.05,
        blackouts=(Blackout(0.05, 0.12, agent=1), Blackout(0.0, 0.03, link=(0, 2))),
        delay=DelayModel("exponential", 2e-3, 5e-2, jitter_mean=1e-2),
    ),
}


def beacons(n: int, n_seq: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Beacon rows (sender, seq, tick, t_send) of n agents at 100 Hz and the distance
    (m) of each to every agent."""
    g = np.random.default_rng(seed)
    rows = np.array([(s, q, q, q * 0.01 + s * 1e-4) for q in range(n_seq) for s in range(n)], dtype=np.float64)
    return rows, g.uniform(20.0, 200.0, (rows.shape[0], n))


def test_one_compiled_pass_decides_every_model() -> None:
    """``decide_link`` with ``Radio.link_args`` in a caller's compiled loop gives the
    causes and arrivals of ``Radio.decide`` broadcast by broadcast, with and without
    memory; ``one_pass`` holds for all of them, ``stateless`` only without memory, and
    ``link_args`` ends in None then."""
    n, n_seq = 6, 30
    rows, dist = beacons(n, n_seq, 3)
    for name, params in MEMORY.items():
        ref = Radio(params, 41, n)
        want_c, want_a = [], []
        for b in range(rows.shape[0]):
            s = int(rows[b, 0])
            rx = np.array([r for r in range(n) if r != s], dtype=np.int64)
            f = ref.decide(s, int(rows[b, 1]), float(rows[b, 3]), rx, dist[b, rx])
            want_c.append(f.cause)
            want_a.append(f.arrival)
        radio = Radio(params, 41, n)
        assert radio.one_pass and radio.stateless == (name == "memoryless")
        assert (radio.link_args()[-1] is None) == (name == "memoryless")
        cause = np.zeros(rows.shape[0] * (n - 1), dtype=np.int8)
        arrival = np.empty(cause.size)
        one_pass(rows, dist, *radio.link_args(), cause, arrival)
        assert np.array_equal(cause, np.concatenate(want_c)), name
        assert np.array_equal(arrival, np.concatenate(want_a)), name
        assert len(set(cause.tolist())) >= (2 if name == "clarke" else 3), name


def test_gauss_markov_fading_is_not_one_pass() -> None:
    """The kept "gauss-markov" chain is decided in numpy: ``one_pass`` is false."""
    radio = Radio(RadioParams(outage="correlated", fading=CorrelatedFading(8.0, model="gauss-markov")), 1, 3)
    assert not radio.one_pass and not radio.stateless


# ------------------------------------------------------------------ any process


#: what two other processes decide (FIFO off: in order is the only order FIFO allows)
ANY_ORDER = replace(MEMORY["everything"], fifo=False)
ROOT = Path(__file__).resolve().parents[2]

CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from tests.radios.test_chains import ANY_ORDER, beacons
    from radios import Radio
    rows, dist = beacons(6, 30, 5)
    radio = Radio(ANY_ORDER, 77, 6)
    keys = [(b, r) for b in range(rows.shape[0]) for r in range(6) if r != int(rows[b, 0])]
    order = np.random.default_rng(int(sys.argv[1])).permutation(len(keys))
    b = np.array([keys[i][0] for i in order])
    r = np.array([keys[i][1] for i in order])
    f = radio.decide_rows(rows, b, r, dist[b, r])
    back = np.argsort(order)
    sys.stdout.write(f.cause[back].tobytes().hex() + " " + f.arrival[back].tobytes().hex())
""")


def test_fates_are_the_same_in_any_process_and_order() -> None:
    """Two other processes, asking every pair of 30 beacon rounds in two random orders
    (bursts going back and forth, Clarke gains tabled in another order), give the
    bits this process gives broadcast by broadcast, in order."""
    rows, dist = beacons(6, 30, 5)
    radio = Radio(ANY_ORDER, 77, 6)
    cause, arrival = [], []
    for b in range(rows.shape[0]):
        s = int(rows[b, 0])
        rx = np.array([r for r in range(6) if r != s], dtype=np.int64)
        f = radio.decide(s, int(rows[b, 1]), float(rows[b, 3]), rx, dist[b, rx])
        cause.append(f.cause)
        arrival.append(f.arrival)
    want = np.concatenate(cause).tobytes().hex() + " " + np.concatenate(arrival).tobytes().hex()
    assert len(set(np.concatenate(cause).tolist())) == 5  # delivered, outage, extra, burst, blackout
    for order_seed in (1, 2):
        got = subprocess.run([sys.executable, "-c", CHILD, str(order_seed)], capture_output=True, text=True,
                             check=True, timeout=300, cwd=ROOT).stdout
        assert got == want


# ------------------------------------------------------------------ plain Python


PLAIN = textwrap.dedent("""
    import json
    import sys
    from tests.radios.test_chains import MEMORY, broadcast_fates
    sys.stdout.write(json.dumps({name: broadcast_fates(params) for name, params in MEMORY.items()}))
""")


def broadcast_fates(params: RadioParams) -> str:
    """The causes and arrivals (hex) of 12 rounds of beacons of 5 agents, broadcast
    by broadcast through ``Radio.decide``."""
    rows, dist = beacons(5, 12, 9)
    radio = Radio(params, 5, 5)
    out = []
    for b in range(rows.shape[0]):
        s = int(rows[b, 0])
        rx = np.array([r for r in range(5) if r != s], dtype=np.int64)
        f = radio.decide(s, int(rows[b, 1]), float(rows[b, 3]), rx, dist[b, rx])
        out.append(f.cause.tobytes().hex() + f.arrival.tobytes().hex())
    return " ".join(out)


def test_kernels_run_as_plain_python_with_the_same_fates() -> None:
    """With numba off (``NUMBA_DISABLE_JIT=1``) every kernel runs as the Python it is
    written in, where numpy checks every index (compiled code does not: a write out
    of bounds corrupts memory silently, as an empty burst table written to once
    did): every model gives the same bits as compiled."""
    import json
    import os

    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    got = subprocess.run([sys.executable, "-W", "ignore", "-c", PLAIN], capture_output=True, text=True,
                         check=True, timeout=600, cwd=ROOT, env=env).stdout
    assert json.loads(got) == {name: broadcast_fates(params) for name, params in MEMORY.items()}
