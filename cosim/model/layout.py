"""The named columns of an agent's tables and parameter vector (what
:mod:`cosim.model.tick` computes on), and the codes of its variants.

* :class:`Own`: ``G``, the agent's own scalars;
* :class:`Slot`: a row of ``S``, one per sender heard, from :attr:`Slot.ESC` the link's
  extremum-seeker state (:class:`cosim.model.esc.Field`);
* :class:`Param`: ``pa``, built by name from :class:`cosim.model.params.AgentParams`;
* :class:`Rule`, :class:`Seek`, :class:`Source`: the codes of the neighbour rules, of the
  graph the seeker runs on and of what J is measured from.
"""

from __future__ import annotations

from enum import IntEnum

from cosim.model import esc as ES


class Own(IntEnum):
    """Columns of ``G``, an agent's own scalars."""

    X = 0  #: true position, m
    Y = 1
    UX = 2  #: velocity command, m/s
    UY = 3
    SLOTS = 4  #: senders heard so far (slots in use)
    RECEIVED = 5  #: beacons taken (not stale)
    STALE = 6  #: beacons dropped as duplicate or overtaken
    BORN = 7  #: links born
    DIED = 8  #: links died
    LINKS = 9  #: current links
    ID = 10  #: the agent's own id
    Z = 11  #: true altitude, m (0 in a planar run)
    UZ = 12  #: climb command, m/s (0 in a planar run)


class Slot(IntEnum):
    """Columns of ``S``, one row per sender heard."""

    SENDER = 0  #: its id
    HEARD = 1  #: 1 once a beacon was taken
    SEQ = 2  #: sequence number of the latest beacon (life * EPOCH + seq)
    T_SEND = 3  #: its send time, s
    X = 4  #: reported position, m
    Y = 5
    VX = 6  #: reported velocity, m/s
    VY = 7
    TX = 8  #: true position at send time, m (emulation header: only the oracle J reads it)
    TY = 9
    LINK = 10  #: 1 while it is a neighbour
    J = 11  #: last measured J of the link
    DIST = 12  #: distance to its known position, m
    CANDIDATE = 13  #: 1: heard within the timeout this tick; 2: a link heard within the hold only (held through a fade)
    PX = 14  #: its known position this tick (extrapolated if asked), m
    PY = 15
    SELECTED = 16  #: passes the neighbour rule this tick (-1: excluded but still a Gabriel witness; 2: a link the seeker does not run on, Param.SEEK or younger than Param.SEEK_AGE; 3: younger, held at its r_hat, Param.YOUNG_HOLD)
    OMEGA = 17  #: the link's dither frequency, rad/s
    R_LAG = 18  #: its distance lagged as the outage estimate lags (Param.J_LAG > 0), m
    T_DIED = 19  #: when its link last died, s (-inf: never, or the sender has restarted since)
    R_CMD = 20  #: the spacing eq. 10 steered the link to this tick, r_hat + a sin(omega t) (r_hat before the seeker's step), m
    Z = 21  #: reported altitude, m (0 in a planar run)
    VZ = 22  #: reported climb rate, m/s
    TZ = 23  #: true altitude at send time, m (emulation header)
    PZ = 24  #: its known altitude this tick (extrapolated if asked), m
    FADE = 25  #: the mean length of its silences (beacons missed in a row) heard so far, s (0: none yet)
    FADES = 26  #: how many silences that mean holds
    #: the fading's coherence time as its packets show it (cosim.model.coherence): the median of its
    #: received SNR, tracked, dB (NaN: no SNR yet)
    TC_LEVEL = 27
    TC_ABOVE = 28  #: 1 while its SNR is above that median (by the hysteresis), 0 below (a lost beacon is below)
    TC_CROSS = 29  #: its up-crossings of the median, forgotten over coherence.MEMORY_S
    TC_TIME = 30  #: the time it was heard over, s, forgotten alike
    #: the dither amplitude its link runs, m: ``Param.A``, or under ``esc.dither = "measured"`` set at the
    #: link's birth from the coherence time the slot measures and low-passed towards it (cosim.model.coherence.dither_m)
    A = 31
    LIVED = 32  #: how long it has been a neighbour since its link was last born new (resumed lives count), s
    ESC = 33  #: first column of the link's extremum-seeker state (cosim.model.esc.Field)


SLOT_WIDTH = Slot.ESC + ES.NE
R_HAT = Slot.ESC + ES.Field.R_HAT  #: the link's r_hat, m
ETA = Slot.ESC + ES.Field.ETA
LEVEL = Slot.ESC + ES.Field.LEVEL


class Param(IntEnum):
    """Entries of ``pa``; :meth:`cosim.model.params.AgentParams.array` fills them by name."""

    DT = 0  #: control tick, s
    MU = 1  #: control gain, 1/s
    OMEGA0 = 2  #: dither frequency, rad/s
    A = 3  #: dither amplitude, m
    PHASE = 4  #: demodulation lag, rad (< 0: from the inner loop, cosim.model.esc.auto_phase)
    OUTAGE_C = 5  #: c of P_out = 1 - exp(-c r^nu_p)
    NU_P = 6
    R_MIN = 7  #: m
    R_X = 8  #: m
    NU_S = 9
    J_SCALE = 10
    RULE = 11  #: code in RULES
    RANGE = 12  #: m
    KNN = 13
    TIMEOUT = 14  #: s
    J_SOURCE = 15  #: code in J_SOURCES
    INTERVAL = 16  #: beacon interval, s
    MAX_DELAY = 17  #: largest delay plus one tick, s
    EXTRAPOLATE = 18  #: 1: extrapolate neighbours' positions by their velocity
    J_LAG = 19  #: > 0: the outage estimate's mean lag, s, by which J from packets and its spacing are lagged alike
    HOLD = 20  #: a link stays while its sender was heard within this, s (>= TIMEOUT; its seeker stands still meanwhile)
    RESUME = 21  #: a link born again within this of its death resumes its estimate, s (0: never, SPEC 2.3)
    SPREAD = 22  #: the links' dither frequencies within OMEGA0 (1 +- SPREAD) (cosim.model.params.link_frequencies)
    N_AGENTS = 23  #: agents in the team
    SEEK = 24  #: code in SEEKS: the links of the law's graph the seeker runs on (the others pull not)
    FADE_HOLD = 25  #: > 0: a link also stays while heard within this many of its mean silences (Slot.FADE), s/s
    HOLD_MAX = 26  #: but never longer than this, s
    #: > 0 (estimator.memory = "measured"): each link's estimator forgets over this many of the coherence
    #: times it measures (cosim.model.coherence), within [MEMORY_MIN, MEMORY_MAX] s; 0: the estimator's tau
    MEMORY_FADES = 27
    MEMORY_MIN = 28  #: s
    MEMORY_MAX = 29  #: s
    INHERIT = 30  #: 1: a link born new (not resumed) starts with r_hat at the median of the agent's sought links' (esc.birth_inherit)
    GABRIEL_KEEP = 31  #: a live Gabriel link dies only for a witness inside its circle shrunk to (1 - this) of its radius squared
    #: > 0 (esc.dither = "measured"): each link's dither amplitude is A sqrt(T_c / DITHER_T0) within
    #: [A, DITHER_MAX] m, T_c the coherence time it measures (cosim.model.coherence.dither_m); 0: A on every link
    DITHER_T0 = 32
    DITHER_MAX = 33  #: m
    DITHER_TAU = 34  #: s: a link's amplitude follows the law low-passed over this (no step in the spacing command)
    SEEK_AGE = 35  #: a link is sought only once it has been a neighbour this long (Slot.LIVED), s (0: from its birth)
    SEEK_LIFE = 36  #: 1: Slot.LIVED counts the link's current life only (neighbours.seek_clock = "life"), 0: since born new
    YOUNG_HOLD = 37  #: 1: a young link (Param.SEEK_AGE) is pulled to its r_hat, its seeker not run (neighbours.seek_young = "hold"); 0: commanded at its spacing
    #: a Gabriel link is born only with no witness inside its circle grown to (1 + this) of its radius squared
    GABRIEL_BIRTH = 38


class Rule(IntEnum):
    """Codes of the neighbour rules (``Param.RULE``, :mod:`cosim.model.neighbours`). Every
    branch on a rule names its members; a code none names is rejected (ValueError)."""

    RANGE = 0
    KNN = 1
    GABRIEL = 2  #: the range rule's links, less those with a witness inside their circle
    FIXED = 3


class Seek(IntEnum):
    """Codes of the graph the seeker runs on (``Param.SEEK``, ``neighbours.seek``), a subgraph
    of the law's neighbours: a law's link outside it is commanded at its own spacing."""

    ALL = 0  #: every link of the law
    GABRIEL = 1  #: its Gabriel links: no other neighbour inside the circle on (i, j)
    RNG = 2  #: its relative-neighbourhood links: no other neighbour nearer to both i and j than r_ij


class Source(IntEnum):
    """Codes of what J is measured from (``Param.J_SOURCE``, ``esc.j_source``)."""

    MODEL = 0  #: J(r_hat + dither), the model
    ORACLE = 1  #: J at the true spacing (the emulation header)
    PACKETS = 2  #: g(r) (1 - the estimated outage)


RULES = {r.name.lower(): int(r) for r in Rule}
SEEKS = {s.name.lower(): int(s) for s in Seek}
J_SOURCES = {s.name.lower(): int(s) for s in Source}
