"""The agents' components from a resolved configuration (``agent.*``,
:mod:`cosim.model.components`), and the check that they can be built."""

from __future__ import annotations

from typing import Any

from cosim.config.errors import ConfigError
from cosim.model import components as C
from cosim.model.components import Parts

Cfg = dict[str, dict[str, Any]]


def parts(cfg: Cfg) -> Parts:
    """The agents' dynamics and controller (``agent.*``) with their parameters: a built-in
    one's from its sub-table, a user one's from ``agent.dynamics_params`` /
    ``agent.controller_params``; a user seeker's and estimator's from ``esc.params`` /
    ``estimator.params``."""
    a = cfg["agent"]
    dyn, ctl = a["dynamics"], a["controller"]
    dp = a[dyn] if dyn in ("double", "unicycle", "3d") else a["dynamics_params"]
    if ctl == "potential":
        n = cfg["neighbours"]
        rng = a["potential"]["range"] or n["range"] or cfg["channel"]["r_x"]
        cp: dict[str, Any] = {"mu": cfg["control"]["mu"], "range": rng}
    else:
        cp = a["controller_params"]
    return Parts(dynamics=dyn, controller=ctl, dynamics_params=tuple(sorted(dp.items())),
                 controller_params=tuple(sorted(cp.items())), seeker=user_seeker(cfg), estimator=user_estimator(cfg),
                 seeker_params=tuple(sorted(cfg["esc"]["params"].items())),
                 estimator_params=tuple(sorted(cfg["estimator"]["params"].items())))


def user_seeker(cfg: Cfg) -> str:
    """``esc.variant`` if it names user code, else ""."""
    v: str = cfg["esc"]["variant"]
    return "" if v in C.VARIANTS else v


def user_estimator(cfg: Cfg) -> str:
    """``estimator.kind`` if it names user code, else ""."""
    k: str = cfg["estimator"]["kind"]
    return "" if k in C.ESTIMATOR_KINDS else k


def user_estimator_lag(cfg: Cfg) -> float:
    """The lag (s) the user's estimator (``estimator.kind``, built with ``estimator.params``)
    declares: its attribute ``lag``, 0 if it has none; a :class:`ConfigError` naming the key
    if it cannot be built or its lag is not one."""
    e = cfg["estimator"]
    try:
        return C.estimator_lag(Parts(estimator=e["kind"], estimator_params=tuple(sorted(e["params"].items()))))
    except ValueError as err:
        raise ConfigError(str(err)) from None


def check(cfg: Cfg) -> None:
    """The agents' dynamics and controller can be built: a user component's module
    imports, its attribute exists and has the interface, its parameters are accepted;
    else a :class:`ConfigError` naming the key."""
    a = cfg["agent"]
    for kind, builtin in (("controller", C.CONTROLLERS), ("dynamics", C.DYNAMICS)):
        if a[kind] in builtin and a[f"{kind}_params"]:
            raise ConfigError(f"agent.{kind}_params = {a[f'{kind}_params']!r} is for a user {kind}; agent.{kind} = "
                              f"{a[kind]!r} is built in (its parameters are the keys agent.<name>.*)")
    for key, user in (("esc.variant", user_seeker(cfg)), ("estimator.kind", user_estimator(cfg))):
        sec, _, name = key.partition(".")
        if not user and cfg[sec]["params"]:
            raise ConfigError(f"{sec}.params = {cfg[sec]['params']!r} is for user code; {key} = {cfg[sec][name]!r} is "
                              f"built in (its parameters are the keys {sec}.*)")
    try:
        C.check(parts(cfg))
    except ValueError as e:
        raise ConfigError(str(e)) from None
