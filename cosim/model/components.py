"""The agent's replaceable parts, by name: built-in ones and user code.

An agent is a composition of named components (:data:`BUILTIN` lists the built-in ones):

* ``agent.dynamics``: ``single`` (default), ``double``, ``unicycle``, ``3d`` (in space)
  (:mod:`cosim.model.dynamics`);
* ``agent.controller``: ``paper`` (default), ``potential`` (:mod:`cosim.model.controllers`);
* the seeker (``esc.variant``), the outage estimator (``estimator.kind``) and the
  neighbour rule (``neighbours.rule``): the compiled variants of the tick, listed in
  :data:`BUILTIN` and chosen by those keys.

A dynamics, controller, seeker or estimator may also be user code, named ``"package.module:attribute"``
(imported by every process that runs agents, so the module must be importable there:
on ``PYTHONPATH`` or installed), or the name of an entry point of the group
:data:`ENTRY_POINTS` of an installed package. The attribute is a class, built once per
agent with the keyword arguments of ``agent.controller_params`` /
``agent.dynamics_params`` / ``esc.params`` / ``estimator.params``, or (a controller) a
plain function ``f(obs) -> (ux, uy)``, (a seeker) a plain step function. A seeker
(:data:`SeekerStep`) and an estimator (:class:`Estimator`) see their own link's
measurements only (cosim/docs/agents.md says what exactly).
A bad name is a :class:`ValueError` naming the key, raised when the configuration is
checked. Whatever user code raises during the run (any exception, and also
``SystemExit``, ``GeneratorExit``, its own ``KeyboardInterrupt``: every
:class:`BaseException`) becomes a :class:`ComponentError` naming the component, the
agent and the time, and so does what it returns that is not its interface's (a
controller's command must be two real finite numbers: ints and floats, not strings,
booleans or complex numbers). The one thing that passes through user code is the
run's own interrupt (:func:`is_interrupt`: SIGINT or SIGTERM), after which a
simulation calls no more user code (:class:`UserCode`).
"""

from __future__ import annotations

import importlib
import importlib.metadata
import inspect
import math
import numbers
import signal
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

import numpy as np

from cosim.jit import jit
from cosim.model import dynamics as D
from cosim.model.controllers import Potential
from cosim.model.esc import NE, VARIANTS
from cosim.model.layout import Slot
from cosim.model.observe import Observation
from cosim.model.tick import RULES
from radios.estimators import KINDS as ESTIMATOR_KINDS
from radios.kernels import HAVE_NUMBA

ENTRY_POINTS = "cosim.components"  #: the entry-point group of user components
DYNAMICS: dict[str, type | None] = {"single": None, "double": D.DoubleIntegrator, "unicycle": D.Unicycle,
                                    "3d": D.Body3D}
CONTROLLERS: dict[str, type | None] = {"paper": None, "potential": Potential}
#: every built-in component, by the key that selects it (None: compiled into the tick)
BUILTIN: dict[str, tuple[str, ...]] = {
    "agent.dynamics": tuple(DYNAMICS), "agent.controller": tuple(CONTROLLERS),
    "esc.variant": tuple(VARIANTS), "estimator.kind": tuple(ESTIMATOR_KINDS), "neighbours.rule": tuple(RULES),
}

Command = Callable[[Observation], tuple[float, float]]
#: a user's seeker: ``step(x, j, r, t, dt, s) -> x'``, the link's state row ``x`` (``esc.NE``
#: floats, columns :class:`cosim.model.esc.Field`; ``x[R_HAT]`` the estimate r_hat, m)
#: ``dt`` (s) later, given the measured index ``j``, the measured spacing ``r`` (m), the
#: time ``t`` (s) and the demodulating ``s = sin(w t - phi)`` of the link's dither
SeekerStep = Callable[[np.ndarray, float, float, float, float, float], np.ndarray]


class Estimator(Protocol):
    """A user's outage estimator of one link (one instance serves every link of an agent:
    the state is the link's, the instance holds only parameters)."""

    def initial(self) -> Any:
        """The state of a link that starts (a new sender, or a new life of one)."""

    def update(self, state: Any, received: int, missed: int, snr_db: float, t: float) -> Any:
        """The state after the link's samples since the last update: ``received`` beacons
        came, ``missed`` were due and did not; ``snr_db``: the SNR the latest received one
        was reported with (dB; NaN: none); ``t``: the latest sample's send time (s)."""

    def value(self, state: Any) -> float:
        """The estimated outage probability, in [0, 1]."""


class ComponentError(RuntimeError):
    """User code raised, or returned what its interface does not allow, during a run."""


class Interrupted(KeyboardInterrupt):
    """The run is stopped by a signal (SIGINT or SIGTERM): what the commands' handlers
    raise (:mod:`cosim.cli.signals`), told apart from a ``KeyboardInterrupt`` that user
    code raises itself."""


def is_interrupt(e: BaseException) -> bool:
    """Whether ``e``, raised out of user code, is the run's interrupt rather than the user
    code's own error: an :class:`Interrupted`, or any ``KeyboardInterrupt`` while Python's
    own SIGINT handler is in place (a library use without the commands' handlers: nothing
    then tells Ctrl-C from user code raising it, so it is taken as Ctrl-C)."""
    if isinstance(e, Interrupted):
        return True
    return isinstance(e, KeyboardInterrupt) and signal.getsignal(signal.SIGINT) is signal.default_int_handler


T = TypeVar("T")


class UserCode:
    """The calls of one simulation's agents into user code (:meth:`call`): what runs now
    (for the message of a run stopped while user code held it), and once the run is
    interrupted (:meth:`halt`), no call more: each raises :class:`Interrupted` instead."""

    def __init__(self) -> None:
        self.halted = False
        #: (key, name, agent, t) of the call under way (the agent: a number, or a function
        #: that tells which, for a call that steps the links of several agents)
        self.running: tuple[str, str, int | Callable[[], int], float] | None = None

    def halt(self) -> None:
        """Call no more user code (the run is interrupted)."""
        self.halted = True

    def describe(self) -> str | None:
        """``key 'name' of agent i at t = ... s`` of the call under way, or None."""
        if self.running is None:
            return None
        key, name, agent, t = self.running
        return f"{key} {name!r} of agent {_which(agent)} at t = {t:.6g} s"

    def call(self, key: str, name: str, agent: int | Callable[[], int], t: float, f: Callable[[], T]) -> T:
        """``f()``, user code of component ``key`` = ``name`` of ``agent`` at ``t`` (s) (or of
        the agent ``agent()`` says, for a call over several agents' links):
        whatever it raises as a :class:`ComponentError` saying so, but the run's interrupt
        (:func:`is_interrupt`), which halts every later call and passes through."""
        if self.halted:
            raise Interrupted
        self.running = (key, name, agent, t)
        try:
            return f()
        except BaseException as e:
            if is_interrupt(e):
                self.halted = True
                raise
            raise failed(key, name, _which(agent), t, e) from e
        finally:
            self.running = None


@dataclass(frozen=True)
class Parts:
    """Which dynamics and controller an agent is made of, with their parameters
    (keyword arguments of their constructors, as sorted (name, value) pairs)."""

    dynamics: str = "single"
    controller: str = "paper"
    dynamics_params: tuple[tuple[str, Any], ...] = ()
    controller_params: tuple[tuple[str, Any], ...] = ()
    seeker: str = ""  #: a user's seeker (``esc.variant``); "": a built-in one
    estimator: str = ""  #: a user's outage estimator (``estimator.kind``); "": a built-in one
    seeker_params: tuple[tuple[str, Any], ...] = ()  #: its class's keyword arguments (``esc.params``)
    estimator_params: tuple[tuple[str, Any], ...] = ()  #: its class's keyword arguments (``estimator.params``)

    @property
    def default(self) -> bool:
        """The paper's agent: everything inside the compiled tick."""
        return self.dynamics == "single" and self.controller == "paper" and not (self.seeker or self.estimator)


def load(key: str, name: str) -> Any:
    """The object ``name`` refers to: ``"module:attribute"`` or an entry point's name;
    a :class:`ValueError` naming ``key`` if there is none."""
    if ":" in name:
        mod, _, attr = name.partition(":")
        if not mod or not attr:
            raise ValueError(f"{key} = {name!r}: expected 'package.module:attribute'")
        try:
            module = importlib.import_module(mod)
        except ImportError as e:
            raise ValueError(f"{key} = {name!r}: cannot import module {mod!r} ({e})") from None
        except Exception as e:  # user code run at import
            raise ValueError(f"{key} = {name!r}: importing {mod!r} raised {type(e).__name__}: {e}") from None
        obj: Any = module
        for part in attr.split("."):
            if not hasattr(obj, part):
                raise ValueError(f"{key} = {name!r}: module {mod!r} has no attribute {attr!r}")
            obj = getattr(obj, part)
        return obj
    for ep in importlib.metadata.entry_points(group=ENTRY_POINTS):
        if ep.name == name:
            try:
                return ep.load()
            except Exception as e:
                raise ValueError(f"{key} = {name!r}: entry point {ep.value!r} failed to load: "
                                 f"{type(e).__name__}: {e}") from None
    builtin = sorted(BUILTIN.get(key, ()))
    raise ValueError(f"{key} must be one of {builtin}, 'package.module:attribute' or an entry point of group "
                     f"{ENTRY_POINTS!r}, got {name!r}")


def _instance(key: str, name: str, obj: Any, params: Mapping[str, Any], needs: tuple[str, ...],
              what: str = "", params_key: str = "") -> Any:
    """``obj`` built with ``params`` (the key ``params_key``, if given) if it is a class,
    checked to have the methods ``needs``."""
    if inspect.isclass(obj):
        try:
            obj = obj(**params)
        except Exception as e:
            given = f"{params_key} = {dict(params)}" if params_key else f"{dict(params)}"
            raise ValueError(f"{key} = {name!r}: building it with {given} raised "
                             f"{type(e).__name__}: {e}") from None
    elif params:
        raise ValueError(f"{key} = {name!r} is a function: it takes no parameters, got {dict(params)}")
    missing = [m for m in needs if not callable(getattr(obj, m, None))]
    if missing:
        raise ValueError(f"{key} = {name!r} is not {what or 'a ' + key.split('.')[-1]}: it has no method {missing[0]}() "
                         f"(see cosim/docs/agents.md)")
    return obj


_COMPILED: dict[Any, Any] = {}


def _compiled_law(key: str, name: str, obj: Any) -> Any:
    law = getattr(type(obj), "law", None)
    if law is None:
        raise ValueError(f"{key} = {name!r} sets jit = True but has no static law(t, own, nbrs, p)")
    if not isinstance(getattr(obj, "p", None), np.ndarray):
        raise ValueError(f"{key} = {name!r} sets jit = True but has no float64 array attribute p")
    if law not in _COMPILED:
        _COMPILED[law] = law if hasattr(law, "py_func") else jit(law)
    return _COMPILED[law]


def controller(parts: Parts, key: str = "agent.controller") -> Command | None:
    """The command function of ``parts.controller`` (None: the compiled ``paper``)."""
    name = parts.controller
    if name in CONTROLLERS and CONTROLLERS[name] is None:
        return None
    obj = CONTROLLERS[name] if name in CONTROLLERS else load(key, name)
    params = dict(parts.controller_params)
    if not inspect.isclass(obj) and callable(obj) and not hasattr(obj, "command"):
        if params:
            raise ValueError(f"{key} = {name!r} is a function: it takes no parameters, got {params}")
        return obj  # type: ignore[no-any-return]
    inst = _instance(key, name, obj, params, ("law",) if getattr(obj, "jit", False) else ("command",))
    if getattr(inst, "jit", False):
        law, p = _compiled_law(key, name, inst), inst.p
        return lambda obs: law(obs.t, obs.own, obs.nbrs, p)  # type: ignore[no-any-return]
    return inst.command  # type: ignore[no-any-return]


def dynamics(parts: Parts, key: str = "agent.dynamics") -> D.Dynamics | None:
    """The body of ``parts.dynamics`` (None: the inline ``single``)."""
    name = parts.dynamics
    if name in DYNAMICS:
        cls = DYNAMICS[name]
        return None if cls is None else cls(**dict(parts.dynamics_params))  # type: ignore[no-any-return]
    return _instance(key, name, load(key, name), dict(parts.dynamics_params),  # type: ignore[no-any-return]
                     ("initial", "update", "output"))


def seeker(parts: Parts, key: str = "esc.variant") -> SeekerStep | None:
    """The step of the user's seeker ``parts.seeker`` (None: a built-in one): a function, or
    a class (built with the keyword arguments ``parts.seeker_params``) with a method
    ``step``; a class with ``jit = True`` has its static ``step`` compiled (numba), called
    from compiled code (:func:`compiled_links`), and takes no parameters."""
    name, params = parts.seeker, dict(parts.seeker_params)
    if not name:
        return None
    obj = load(key, name)
    if inspect.isclass(obj) and getattr(obj, "jit", False):
        if params:
            raise ValueError(f"esc.params = {params}: {key} = {name!r} sets jit = True, whose static step takes "
                             "no parameters")
        f = getattr(obj, "step", None)
        if f is None:
            raise ValueError(f"{key} = {name!r} sets jit = True but has no static step(x, j, r, t, dt, s)")
        if f not in _COMPILED:
            _COMPILED[f] = f if hasattr(f, "py_func") else _compile_user(f)
        return _COMPILED[f]  # type: ignore[no-any-return]
    if not inspect.isclass(obj) and callable(obj) and not hasattr(obj, "step"):
        if params:
            raise ValueError(f"{key} = {name!r} is a function: it takes no parameters, got esc.params = {params}")
        return obj  # type: ignore[no-any-return]
    return _instance(key, name, obj, params, ("step",), "a seeker",  # type: ignore[no-any-return]
                     "esc.params").step


def _compile_user(f: Any) -> Any:
    """``f`` compiled by numba, not cached on disk: numba freezes the globals a function
    reads when it compiles it, and its disk cache notices only the source file changing,
    so a cached user function could run with the values of another process's globals."""
    import numba

    return numba.njit(nogil=True)(f)


_LOOPS: dict[Any, Any] = {}
#: a compiled seeker's loop over a batch of links: ``loop(S3, at, inp, m, t, dt, out, done)``
LinksLoop = Callable[[np.ndarray, np.ndarray, np.ndarray, int, float, float, np.ndarray, np.ndarray], None]


def compiled_links(step: SeekerStep) -> LinksLoop | None:
    """For a compiled seeker (``jit = True``): one compiled call that steps a batch of
    links, ``loop(S3, at, inp, m, t, dt, out, done)``: for each ``q < m``, the link of row
    ``at[q, 0]``, slot ``at[q, 1]`` of the tables ``S3`` (a copy of its state goes to the
    step, with ``inp[q]`` = (j, r, s)), its new state into ``out[q]``; ``done[0]``: the
    link under way (which agent's step failed). Compiled once per step and process (not
    cached on disk: it calls the user's function). None for a seeker in Python (or
    without numba)."""
    if not (HAVE_NUMBA and hasattr(step, "py_func")):
        return None
    if step not in _LOOPS:
        import numba

        esc = int(Slot.ESC)

        def loop(S3: np.ndarray, at: np.ndarray, inp: np.ndarray, m: int, t: float, dt: float, out: np.ndarray,
                 done: np.ndarray) -> None:
            for q in range(m):
                done[0] = q
                y = step(S3[at[q, 0], at[q, 1], esc:].copy(), inp[q, 0], inp[q, 1], t, dt, inp[q, 2])
                if y.shape[0] != out.shape[1]:
                    raise ValueError("a seeker's step returned a state of the wrong length")
                for c in range(out.shape[1]):
                    out[q, c] = y[c]

        _LOOPS[step] = numba.njit(nogil=True)(loop)
    return _LOOPS[step]  # type: ignore[no-any-return]


@dataclass(frozen=True)
class CompiledEstimator:
    """A user's outage estimator with ``jit = True``: ``loop(Ob, ns, X, p, bad)``, one
    compiled call for the first ``ns`` links of an agent (their rows of the observers' table
    ``Ob``, their states the rows of ``X``, ``width`` floats each), which writes each
    estimate for the tick to read; ``bad``: (slot, value) of an estimate outside [0, 1]
    (then the loop stops; slot -1: none). ``p``: the estimator's parameters, ``lag`` its lag."""

    loop: Callable[[np.ndarray, int, np.ndarray, np.ndarray, np.ndarray], None]
    width: int
    p: np.ndarray
    lag: Any = 0.0


def estimator(parts: Parts, key: str = "estimator.kind") -> Estimator | CompiledEstimator | None:
    """The user's outage estimator ``parts.estimator`` (None: a built-in one): a class
    (built with the keyword arguments ``parts.estimator_params``) or an object with the
    methods of :class:`Estimator`; one with ``jit = True`` has static ``initial(p)``,
    ``update(x, received, missed, snr_db, t, p)`` and ``value(x, p)`` on a link's state
    ``x`` (``width`` floats) and its parameters ``p`` (a float64 array), compiled
    (:class:`CompiledEstimator`)."""
    name = parts.estimator
    if not name:
        return None
    jitted = bool(getattr(load(key, name), "jit", False))
    inst = _instance(key, name, load(key, name), dict(parts.estimator_params), ("initial", "update", "value"),
                     "an outage estimator", "estimator.params")
    if not jitted:
        return inst  # type: ignore[no-any-return]
    width, p = getattr(inst, "width", None), getattr(inst, "p", np.zeros(0))
    if not isinstance(width, int) or isinstance(width, bool) or width < 1:
        raise ValueError(f"{key} = {name!r} sets jit = True but has no int attribute width >= 1 (a link's state)")
    if not isinstance(p, np.ndarray) or p.dtype != np.float64:
        raise ValueError(f"{key} = {name!r} sets jit = True but its attribute p is not a float64 array")
    return CompiledEstimator(_estimator_loop(type(inst)), width, p, getattr(inst, "lag", 0.0))


def _estimator_loop(cls: type) -> Any:
    """The compiled loop of a ``jit = True`` estimator class (once per class and process)."""
    if cls in _LOOPS:
        return _LOOPS[cls]
    import numba

    from radios import kernels as EK

    initial, update, value = (_compile_user(getattr(cls, m)) for m in ("initial", "update", "value"))
    fresh, rec, mis, snr, ts = EK.EXT_FRESH, EK.EXT_RECEIVED, EK.EXT_MISSED, EK.EXT_SNR, EK.EXT_T
    taken = EK.external_taken

    def loop(Ob: np.ndarray, ns: int, X: np.ndarray, p: np.ndarray, bad: np.ndarray) -> None:
        for s in range(ns):
            row = Ob[s]
            if row[fresh] > 0.0:
                X[s] = initial(p)
            n_rec, n_mis = int(row[rec]), int(row[mis])
            if not (row[fresh] > 0.0 or n_rec or n_mis):
                continue
            X[s] = update(X[s].copy(), n_rec, n_mis, row[snr], row[ts], p)
            v = value(X[s], p)
            if not 0.0 <= v <= 1.0:
                bad[0], bad[1] = s, v
                return
            taken(row, v)

    _LOOPS[cls] = numba.njit(nogil=True)(loop)
    return _LOOPS[cls]


def estimator_lag(parts: Parts, key: str = "estimator.kind") -> float:
    """The mean lag (s) of the user's estimator ``parts.estimator`` behind its input, as
    it declares it: its attribute ``lag`` (0 if it has none); a :class:`ValueError` naming
    ``key`` if that is not a finite real number >= 0."""
    lag = getattr(estimator(parts, key), "lag", 0.0)
    if not is_real(lag) or not math.isfinite(float(lag)) or float(lag) < 0.0:
        raise ValueError(f"{key} = {parts.estimator!r}: its lag = {lag!r} must be a finite number of seconds >= 0")
    return float(lag)


def check(parts: Parts) -> None:
    """Build every part once, so that a bad name or bad parameters show before the run."""
    controller(parts)
    dynamics(parts)
    seeker(parts)
    if parts.estimator:
        estimator_lag(parts)


# -- calling user code during a run --------------------------------------------------
def _which(agent: int | Callable[[], int]) -> int:
    return agent if isinstance(agent, int) else agent()


def failed(key: str, name: str, agent: int, t: float, e: BaseException) -> ComponentError:
    return ComponentError(f"{key} {name!r} of agent {agent} failed at t = {t:.6g} s: {type(e).__name__}: {e}")


def is_real(x: Any) -> bool:
    """Whether ``x`` is a real number: a Python or numpy int or float (a 0-d numpy array
    of one too); not a bool, a string, a complex number, ``None``."""
    if isinstance(x, np.ndarray) and x.ndim == 0:
        x = x[()]
    return isinstance(x, numbers.Real) and not isinstance(x, bool | np.bool_)


def seeker_state(name: str, agent: int, t: float, v: Any) -> np.ndarray:
    """A user seeker's new state ``v`` as ``esc.NE`` finite floats (an array or sequence of
    ints or floats), or a :class:`ComponentError` saying what it was."""
    x = np.asarray(v) if isinstance(v, np.ndarray | list | tuple) else None
    if x is None or x.shape != (NE,) or x.dtype.kind not in "fiu" or not np.isfinite(x).all():
        raise ComponentError(f"esc.variant {name!r} of agent {agent} returned {v!r} at t = {t:.6g} s: expected "
                             f"the link's state, {NE} finite real numbers (cosim.model.esc.Field)")
    return x.astype(np.float64, copy=False)


def outage(name: str, agent: int, t: float, v: Any) -> float:
    """A user estimator's value ``v`` as a probability, or a :class:`ComponentError`."""
    if not is_real(v) or not 0.0 <= float(v) <= 1.0:
        raise ComponentError(f"estimator.kind {name!r} of agent {agent} returned {v!r} at t = {t:.6g} s: expected "
                             "an outage probability in [0, 1]")
    return float(v)


def two_finite(key: str, name: str, agent: int, t: float, v: Any) -> tuple[float, float]:
    """``v`` as two finite floats (two real numbers: :func:`is_real`), or a
    :class:`ComponentError` saying what it was."""
    where = f"{key} {name!r} of agent {agent} returned {v!r} at t = {t:.6g} s"
    try:
        parts = list(v)
    except TypeError:
        parts = None
    if parts is None or len(parts) != 2 or not all(is_real(c) for c in parts):
        raise ComponentError(f"{where}: expected two real numbers (ux, uy), m/s") from None
    a, b = float(parts[0]), float(parts[1])
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ComponentError(f"{where}: not finite")
    return a, b
