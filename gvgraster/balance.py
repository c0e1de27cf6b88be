"""Load balancing: how many robots each GVG cell gets (the paper's Section III).

The pipeline is

1. :func:`algorithm1` -- a distributed, mass-conserving weighted consensus.
   Each cell i holds a robot-mass m_i (initially its robot count K_i) and
   has a mass e_i; its load is x_i = m_i / e_i.  Rounds of pairwise
   averaging over a matching drive every load to K / e, so m_i converges
   to the ideal share K*_i = K e_i / e.
2. :func:`clamp_ideal` -- the ideal shares, clamped so that every cell gets
   at least one robot: K*_i = max(1, mu m_i) with mu chosen so that the
   K*_i still sum to K (water-filling).
3. :func:`algorithm2` -- the paper's randomized quantized consensus on
   c_i = K_i - floor(K*_i): offer to the neighbour of smallest c, accept
   the offer of largest c, pass one robot.  It ends in a configuration of
   Theorem 1 (every c_i in {floor(c_bar), ceil(c_bar)}).
4. :func:`ideal_phase` (``method="ideal"`` only) -- a distributed
   correction that moves the extra robots to the cells that Definition 2
   names (the largest fractional parts), so that S_f = S_p.

:func:`allocate` runs them all and returns an :class:`Allocation`.

Where the implementation deviates from the paper's text, and why, is in
docs/balance.md (in short: Algorithm 1 conserves robots and runs on a
matching; K_i >= 1 is guaranteed by the clamp; a cell passes only robots it
holds; Theorem 2's bound is corrected by a factor of two).

Shapes: E cells, K robots, R rounds, T transfers.  Cells are numbered
0..E-1 and the cell graph is a :class:`networkx.Graph` on exactly those
nodes (self-loops are ignored).

Load-balancing function: S = sum_i |K_i - K*_i|.  The paper writes
sum_i |c_i - K*_i|, which mixes a count relative to floor(K*_i) with an
absolute share; the reading used here, S = sum_i |c_i - {K*_i}| =
sum_i |K_i - K*_i|, is the one its proof of Theorem 2 computes.

Randomness (tie-breaks) comes only from the ``rng`` argument, normalised
with :func:`numpy.random.default_rng`; the same seed gives the same result.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from typing import NamedTuple, Sequence, Union

import networkx as nx
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

from numpy.typing import ArrayLike

from gvgraster.exceptions import BalanceError

#: A seed or a generator (:func:`numpy.random.default_rng`).
RngLike = Union[None, int, np.random.Generator]

__all__ = [
    "METHODS",
    "ConsensusResult",
    "PassingResult",
    "Allocation",
    "algorithm1",
    "clamp_ideal",
    "algorithm2",
    "ideal_phase",
    "allocate",
    "allocate_parts",
    "split_robots",
    "imbalance",
    "ideal_counts",
    "ideal_imbalance",
    "s2",
    "theorem2_bound",
    "is_balanced",
    "load_cell_graph",
    "allocation_to_dict",
]

#: The allocation methods of :func:`allocate`.
METHODS = ("paper", "ideal")

#: Ideal shares this close to an integer are taken as that integer (see
#: :func:`clamp_ideal`); Algorithm 1 is stopped long before its error
#: reaches this size.
_SNAP = 1e-9


# --------------------------------------------------------------------------
# Results


class ConsensusResult(NamedTuple):
    """Result of :func:`algorithm1`.

    Attributes
    ----------
    ideal : (E,) ndarray of float64
        The robot-mass of every cell after the last round: the ideal shares
        K*_i, approximately K e_i / e.
    history : (R + 1, E) ndarray of float64
        The robot-mass of every cell before round 1 (row 0) and after every
        round.  Every row sums to K.
    rounds : int
        R, the number of rounds run.
    messages : int
        Messages sent: in every round each cell sends its (m_i, e_i) to each
        neighbour (2 per edge), plus one per offer, acceptance and
        confirmation.
    converged : bool
        Whether the stopping test held before the round limit.
    """

    ideal: np.ndarray
    history: np.ndarray
    rounds: int
    messages: int
    converged: bool


class PassingResult(NamedTuple):
    """Result of :func:`algorithm2` and :func:`ideal_phase`.

    Attributes
    ----------
    final : (E,) ndarray of int64
        Robot counts K_i after the last round.
    history : (R + 1, E) ndarray of int64
        Counts before round 1 (row 0) and after every round.
    transfers : tuple of (int, int, int)
        Every robot passed, as (round, from_cell, to_cell), in round order;
        round r moves a robot between ``history[r - 1]`` and ``history[r]``.
        The two cells are always adjacent.
    rounds : int
        R, the number of rounds run.
    messages : int
        Messages sent (see the function's Notes).
    balanced : bool
        Whether the final counts satisfy Theorem 1 (:func:`is_balanced`).
    """

    final: np.ndarray
    history: np.ndarray
    transfers: tuple
    rounds: int
    messages: int
    balanced: bool


@dataclass(frozen=True)
class Allocation:
    """The allocation of K robots to E cells computed by :func:`allocate`.

    Attributes
    ----------
    robots : int
        K, the number of robots.
    method : str
        ``"paper"`` or ``"ideal"``.
    masses : (E,) ndarray of float64
        Cell masses e_i.
    consensus : (E,) ndarray of float64
        Algorithm 1's output, approximately K e_i / e (before the clamp).
    converged : bool
        Whether Algorithm 1 met its tolerance within its round limit (if
        not, `consensus` is only an approximation, though it still sums
        to K).
    ideal : (E,) ndarray of float64
        The ideal shares K*_i after the clamp (every K*_i >= 1; they sum
        to K).
    initial : (E,) ndarray of int64
        Initial robot counts.
    final : (E,) ndarray of int64
        Final robot counts K_i (sum K, every K_i >= 1).
    S_final : float
        S_f = sum_i |K_i - K*_i| of the final counts.
    S_ideal : float
        S_p, the same for the ideal configuration of Definition 2.
    S2 : int
        S_2 = min(E - S_1, S_1), S_1 = sum of the fractional parts of K*.
    bound : float
        The corrected Theorem 2 bound on S_f (:func:`theorem2_bound`).
    rounds : dict of str to int
        Rounds per phase: ``"algorithm1"``, ``"clamp"``, ``"algorithm2"``,
        ``"ideal"`` (0 for the paper method).
    messages : dict of str to int
        Messages per phase, same keys.
    history : (R + 1, E) ndarray of int64
        Counts before Algorithm 2 and after every round of Algorithm 2 and
        of the ideal phase (for a figure of K_i against rounds).
    consensus_history : (R1 + 1, E) ndarray of float64
        Algorithm 1's robot-mass per round.
    transfers : tuple of (int, int, int)
        Every robot passed, (round, from_cell, to_cell), rounds numbered as
        the rows of `history`.  Replaying them from `initial` gives `final`.
    """

    robots: int
    method: str
    masses: np.ndarray
    consensus: np.ndarray
    converged: bool
    ideal: np.ndarray
    initial: np.ndarray
    final: np.ndarray
    S_final: float
    S_ideal: float
    S2: int
    bound: float
    rounds: dict
    messages: dict
    history: np.ndarray
    consensus_history: np.ndarray
    transfers: tuple


# --------------------------------------------------------------------------
# Validation and the cell network


class _Network(NamedTuple):
    """Arcs of the cell graph, both directions, sorted by source cell."""

    n_cells: int
    src: np.ndarray  # (A,) source cell of every arc
    dst: np.ndarray  # (A,) target cell
    start: np.ndarray  # (E,) index of each cell's first arc (every cell has one if E >= 2)
    edges: np.ndarray  # (M, 2) undirected edges, u < v


def _network(graph, n_cells):
    """Check the cell graph and build its arc arrays."""
    if not isinstance(graph, nx.Graph):
        raise TypeError(f"graph must be a networkx.Graph, got {type(graph).__name__}")
    if graph.is_directed():
        raise TypeError("graph must be undirected (cell adjacency is symmetric)")
    nodes = set(graph.nodes)
    expected = set(range(n_cells))
    if nodes != expected:
        missing = sorted(expected - nodes)[:5]
        extra = sorted(map(repr, nodes - expected))[:5]
        raise ValueError(
            f"graph must have exactly the nodes 0..{n_cells - 1} (one per cell); "
            f"missing {missing}, unexpected {extra}"
        )
    if n_cells > 1 and not nx.is_connected(graph):
        components = sorted((sorted(c) for c in nx.connected_components(graph)), key=lambda c: c[0])
        shown = ", ".join("{" + ", ".join(map(str, c[:4])) + (", ..." if len(c) > 4 else "") + "}"
                          for c in components[:4])
        raise BalanceError(
            f"the cell graph is disconnected ({len(components)} components: {shown}); "
            "robots cannot move between components, so balance each one separately"
        )
    pairs = {(min(u, v), max(u, v)) for u, v in graph.edges() if u != v}
    edges = np.array(sorted(pairs), dtype=np.intp).reshape(-1, 2)
    src = np.concatenate([edges[:, 0], edges[:, 1]])
    dst = np.concatenate([edges[:, 1], edges[:, 0]])
    order = np.lexsort((dst, src))
    src, dst = src[order], dst[order]
    degree = np.bincount(src, minlength=n_cells)
    start = np.concatenate([[0], np.cumsum(degree)[:-1]]).astype(np.intp)
    return _Network(n_cells, src, dst, start, edges)


def _masses(masses):
    masses = np.array(masses, dtype=np.float64)
    if masses.ndim != 1 or masses.size == 0:
        raise ValueError(f"masses must be a non-empty 1-D array, got shape {masses.shape}")
    if not np.isfinite(masses).all() or (masses < 0).any():
        raise ValueError("masses must be finite and non-negative")
    zero = np.flatnonzero(masses == 0)
    if zero.size:
        raise BalanceError(
            f"every cell needs a positive mass, but cells {zero[:10].tolist()} have mass 0 "
            "(is the density zero on them?); the load K_i / e_i of such a cell is undefined"
        )
    return masses


def _counts(counts, n_cells, *, integer=True, name="counts"):
    array = np.array(counts)
    if array.shape != (n_cells,):
        raise ValueError(f"{name} must have shape ({n_cells},), got {array.shape}")
    if array.dtype == bool or not np.issubdtype(array.dtype, np.number):
        raise ValueError(f"{name} must be numbers, got dtype {array.dtype}")
    values = array.astype(np.float64)
    if not np.isfinite(values).all() or (values < 0).any():
        raise ValueError(f"{name} must be finite and non-negative")
    if not integer:
        return values
    if (values != np.round(values)).any():
        raise ValueError(f"{name} must be whole numbers of robots")
    return values.astype(np.int64)


def _ideal(ideal, n_cells=None):
    ideal = np.array(ideal, dtype=np.float64)
    if ideal.ndim != 1 or ideal.size == 0 or (n_cells is not None and ideal.size != n_cells):
        raise ValueError(f"ideal must be a 1-D array with one share per cell, got shape {ideal.shape}")
    if not np.isfinite(ideal).all() or (ideal < 0).any():
        raise ValueError("ideal shares must be finite and non-negative")
    return ideal


def _robots(ideal, robots):
    """K and beta = K - sum floor(K*), checked against the shares."""
    if robots is None:
        robots = int(round(ideal.sum()))
    robots = int(robots)
    floors = np.floor(ideal + _SNAP).astype(np.int64)  # 12.9999999999 counts as 13
    beta = robots - int(floors.sum())
    if not 0 <= beta < ideal.size or abs(ideal.sum() - robots) > 1e-6 * max(1, robots):
        raise ValueError(
            f"ideal shares sum to {ideal.sum():.9g}, which does not match {robots} robots"
        )
    return robots, floors, beta


# --------------------------------------------------------------------------
# The offer / accept handshake shared by both algorithms


def _handshake(values, net, rng, can_offer, *, matching, rtol=0.0):
    """One offering and accepting phase.

    Every cell that may offer selects the neighbour of minimum value
    (uniformly random among ties) and offers to it if that value is lower
    than its own (by more than ``rtol`` times the larger of the two).
    Every cell that received offers considers the one of maximum value
    (uniformly random among ties) and sends it an acceptance.

    With ``matching``, a cell that both made an offer and received some
    accepts only if the incoming difference exceeds its outgoing one, and a
    cell whose offer is accepted confirms only if it accepted nothing; the
    confirmed pairs form a matching (each cell in at most one pair).

    Returns (senders, receivers, messages): senders are distinct, receivers
    are distinct, and messages counts offers, acceptances and
    confirmations.
    """
    empty = np.empty(0, dtype=np.intp)
    if net.src.size == 0:
        return empty, empty, 0
    keys = rng.random(net.src.size)
    order = np.lexsort((keys, values[net.dst], net.src))
    chosen = net.dst[order[net.start]]
    if rtol:
        scale = np.maximum(np.abs(values), np.abs(values[chosen]))
        lower = values - values[chosen] > rtol * scale
    else:
        lower = values[chosen] < values
    offer = lower & can_offer
    offerers = np.flatnonzero(offer)
    targets = chosen[offerers]
    if offerers.size == 0:
        return empty, empty, 0
    keys = rng.random(offerers.size)
    order = np.lexsort((keys, -values[offerers], targets))
    grouped = targets[order]
    first = np.ones(grouped.size, dtype=bool)
    first[1:] = grouped[1:] != grouped[:-1]
    best = order[first]
    senders, receivers = offerers[best], targets[best]
    if not matching:
        return senders, receivers, offerers.size + best.size
    n = values.size
    outgoing = np.full(n, -np.inf)
    outgoing[offerers] = values[offerers] - values[targets]
    incoming = np.full(n, -np.inf)
    incoming[receivers] = values[senders] - values[receivers]
    accepts = incoming > outgoing  # only cells that received an offer
    sent = accepts[receivers]
    senders, receivers = senders[sent], receivers[sent]
    confirmed = ~accepts[senders]
    messages = offerers.size + senders.size + int(confirmed.sum())
    return senders[confirmed], receivers[confirmed], messages


# --------------------------------------------------------------------------
# Algorithm 1


def _loads_agree(x, edges, tol):
    if edges.size == 0:
        return True
    a, b = x[edges[:, 0]], x[edges[:, 1]]
    return bool((np.abs(a - b) <= tol * np.maximum(np.abs(a), np.abs(b))).all())


def algorithm1(masses, graph, counts, *, rounds=100_000, tol=1e-12, rng=None):
    """The paper's Algorithm 1, made mass-conserving: ideal shares K*_i.

    Synchronous rounds.  In every round each cell i knows its own and its
    neighbours' robot-mass m and mass e (so their loads x = m / e):

    * offering: i picks the neighbour j of minimum load (random among ties)
      and, if x_j < x_i, offers to it (loads within the relative `tol` of
      each other count as equal: otherwise two cells one rounding error
      apart would pair with each other forever, a no-op that blocks their
      other neighbours);
    * accepting: a cell that received offers takes the one from the
      highest load (random among ties); if it made an offer itself, it
      sends the acceptance only if that incoming difference is larger than
      its own outgoing one;
    * confirming: a cell whose offer was accepted confirms unless it sent
      an acceptance itself, so every cell ends in at most one pair: a
      matching;
    * averaging: each confirmed pair (i, j) moves
      delta = e_i e_j (x_i - x_j) / (e_i + e_j) of robot-mass from i to j,
      which leaves both at the common load (m_i + m_j) / (e_i + e_j).

    Every step keeps sum_i m_i = K exactly (up to rounding), and the sum
    of e_i x_i^2 falls by e_i e_j (x_i - x_j)^2 / (e_i + e_j) per pair; the
    loads converge to K / e, so m_i -> K e_i / e.  Some pair forms in every
    round in which any offer is made: follow the acceptances upwards from a
    cell that made no offer; the loads increase along the chain, so it ends
    at a cell that accepted nothing, and that cell confirms.

    Parameters
    ----------
    masses : (E,) array_like of float
        Cell masses e_i > 0.
    graph : networkx.Graph
        Cell adjacency on the nodes 0..E-1, connected.
    counts : (E,) array_like of float
        Initial robot counts K_i >= 0 (real values are accepted).
    rounds : int, optional
        The round limit t_1.
    tol : float, optional
        Stop as soon as every edge (i, j) has
        |x_i - x_j| <= tol * max(x_i, x_j) (a relative, unit-free test).
    rng : None, int or numpy.random.Generator, optional
        Source of the tie-breaks.

    Returns
    -------
    ConsensusResult
        ``(ideal, history, rounds, messages, converged)``.

    Raises
    ------
    BalanceError
        If the graph is disconnected or a mass is zero.

    Notes
    -----
    The paper's line 6 halves the load difference, x_i -= dx, x_j += dx,
    which conserves sum_i x_i but not the robots sum_i e_i x_i unless the
    two masses are equal; it converges to the plain average of the loads
    and so to shares that do not sum to K.  The paper's published K* sum
    to 20 = K, so it must have used the conserving step.  The stopping test
    is evaluated by the simulator over all edges (a deployed system runs a
    fixed t_1).  Each round costs O(E + M log M) for M edges.
    """
    rng = np.random.default_rng(rng)
    e = _masses(masses)
    n = e.size
    m = _counts(counts, n, integer=False)
    net = _network(graph, n)
    rounds = int(rounds)
    if rounds < 0:
        raise ValueError(f"rounds must be non-negative, got {rounds}")
    history = [m.copy()]
    messages = 0
    used = 0
    everyone = np.ones(n, dtype=bool)
    converged = _loads_agree(m / e, net.edges, tol)
    while not converged and used < rounds:
        x = m / e
        i, j, sent = _handshake(x, net, rng, everyone, matching=True, rtol=tol)
        delta = (e[j] * m[i] - e[i] * m[j]) / (e[i] + e[j])
        m[i] -= delta
        m[j] += delta
        used += 1
        messages += net.src.size + sent
        history.append(m.copy())
        converged = _loads_agree(m / e, net.edges, tol)
    return ConsensusResult(m, np.array(history), used, messages, converged)


def clamp_ideal(shares, robots=None, *, snap=_SNAP):
    """Clamp ideal shares to at least one robot per cell (water-filling).

    Returns K*_i = max(1, mu s_i) with the single mu > 0 for which the K*_i
    sum to `robots`; this is the minimiser of sum_i K*_i^2 / s_i subject to
    K*_i >= 1 and sum_i K*_i = K, so shares above 1 keep their proportions.
    Then floor(K*_i) >= 1 for every cell, and a configuration of Theorem 1
    (c_i in {0, 1}) has K_i >= 1.  Shares within `snap` of an integer are
    set to that integer: they are indistinguishable from it at Algorithm 1's
    precision, and leaving them at 1.9999999999 would change floor(K*_i).

    Parameters
    ----------
    shares : (E,) array_like of float
        Shares s_i >= 0 (Algorithm 1's output), summing to `robots`.
    robots : int, optional
        K; by default the rounded sum of the shares.
    snap : float, optional
        Absolute tolerance, in robots, of the snap to integers.

    Returns
    -------
    ideal : (E,) ndarray of float64
        Clamped shares, each >= 1, summing to K (to about E * snap).

    Raises
    ------
    BalanceError
        If K < E: there are not enough robots for one per cell.

    Notes
    -----
    At most E passes of O(E).  This step is computed centrally from the
    consensus values; see docs/balance.md for what a distributed version
    costs (:func:`allocate` reports that cost as the ``"clamp"`` phase).
    """
    shares = _ideal(shares)
    n = shares.size
    robots = int(round(shares.sum())) if robots is None else int(robots)
    if robots < n:
        raise BalanceError(
            f"{robots} robots for {n} cells: need at least one robot per cell; "
            f"add {n - robots} robots or merge cells"
        )
    clamped = np.zeros(n, dtype=bool)
    while True:
        free = ~clamped
        total = shares[free].sum()
        if not free.any() or total <= 0:
            mu = 0.0
            clamped[:] = True
            break
        mu = (robots - clamped.sum()) / total
        grown = clamped | (mu * shares < 1)
        if (grown == clamped).all():
            break
        clamped = grown
    ideal = np.where(clamped, 1.0, mu * shares)
    nearest = np.round(ideal)
    close = np.abs(ideal - nearest) <= snap
    ideal[close] = nearest[close]
    return np.maximum(ideal, 1.0)


# --------------------------------------------------------------------------
# Algorithm 2


def is_balanced(counts, ideal):
    """Whether counts satisfy Theorem 1 for ideal shares K*.

    True when every c_i = K_i - floor(K*_i) lies in {floor(c_bar),
    ceil(c_bar)}, i.e. max(c) - min(c) <= 1.
    """
    counts = np.asarray(counts)
    c = counts - np.floor(np.asarray(ideal, dtype=np.float64)).astype(np.int64)
    return bool(c.max() - c.min() <= 1)


def algorithm2(ideal, graph, counts, *, rounds=80, until_balanced=True, max_rounds=100_000,
               physical=True, rng=None):
    """The paper's Algorithm 2: integer robot counts near the ideal shares.

    On c_i = K_i - floor(K*_i), every synchronous round has three phases,
    as in the paper's pseudo-code:

    * offering: cell i selects a neighbour j_o of minimum c (uniformly at
      random among ties) and, if c_{j_o} < c_i, sends it an offer;
    * accepting: a cell that received offers selects the one of maximum c
      (uniformly at random among ties) and sends an acceptance;
    * passing: a cell that received an acceptance passes one robot to the
      accepting cell.

    A cell makes at most one offer, so it receives at most one acceptance
    and passes at most one robot; each cell also accepts at most one offer.
    Every transfer is +1 / -1 between adjacent cells, so each round keeps
    the total K.  (A cell may pass a robot and receive one in the same
    round; the transfers form disjoint directed paths, never cycles,
    because c strictly decreases along each.)

    Parameters
    ----------
    ideal : (E,) array_like of float
        Ideal shares K*_i (for K_i >= 1, clamped ones, see
        :func:`clamp_ideal`).
    graph : networkx.Graph
        Cell adjacency on the nodes 0..E-1, connected.
    counts : (E,) array_like of int
        Initial robot counts K_i >= 0.
    rounds : int, optional
        Rounds to run (the paper's t_2 - t_1 = 80).
    until_balanced : bool, optional
        If True, keep running after `rounds` until the counts satisfy
        Theorem 1 (:func:`is_balanced`); the simulator checks this
        globally, which the cells themselves cannot.
    max_rounds : int, optional
        Hard cap on the rounds when `until_balanced`.
    physical : bool, optional
        If True (the default), a cell that holds no robot makes no offer:
        it cannot pass a robot it does not have.  The pseudo-code compares
        only c values, and c_i > c_j can hold with K_i = 0 (a cell below
        its floor next to one further below); with ``physical=False`` the
        pseudo-code is followed verbatim and counts can go negative during
        the run.
    rng : None, int or numpy.random.Generator, optional
        Source of the tie-breaks.

    Returns
    -------
    PassingResult
        ``(final, history, transfers, rounds, messages, balanced)``.

    Raises
    ------
    BalanceError
        If the graph is disconnected, or `until_balanced` and Theorem 1
        does not hold after `max_rounds` rounds.

    Notes
    -----
    Messages per round: each cell sends its c to each neighbour (2 per
    edge), plus one per offer and one per acceptance; passing a robot is a
    transfer, not a message.  Each round costs O(E + M log M).  After the
    counts balance, transfers continue between cells whose c differ by
    one (the oscillation of the paper's Fig. 3), so which cells hold the
    extra robots at the end is random.
    """
    rng = np.random.default_rng(rng)
    ideal = _ideal(ideal)
    n = ideal.size
    counts = _counts(counts, n)
    net = _network(graph, n)
    rounds, max_rounds = int(rounds), int(max_rounds)
    if rounds < 0 or max_rounds < rounds:
        raise ValueError(f"need 0 <= rounds <= max_rounds, got {rounds} and {max_rounds}")
    floors = np.floor(ideal).astype(np.int64)
    k = counts.copy()
    history = [k.copy()]
    transfers = []
    messages = 0
    used = 0
    anyone = np.ones(n, dtype=bool)
    while True:
        if used >= rounds and (not until_balanced or is_balanced(k, ideal)):
            break
        if used >= max_rounds:
            raise BalanceError(
                f"Algorithm 2 did not reach a balanced configuration (Theorem 1) within "
                f"max_rounds={max_rounds} rounds; raise max_rounds"
            )
        c = k - floors
        can_offer = k >= 1 if physical else anyone
        senders, receivers, sent = _handshake(c, net, rng, can_offer, matching=False)
        k[senders] -= 1
        k[receivers] += 1
        used += 1
        messages += net.src.size + sent
        order = np.argsort(senders, kind="stable")
        transfers.extend((used, int(a), int(b)) for a, b in zip(senders[order], receivers[order]))
        history.append(k.copy())
    return PassingResult(k, np.array(history, dtype=np.int64), tuple(transfers), used, messages,
                         is_balanced(k, ideal))


# --------------------------------------------------------------------------
# The ideal configuration and the load-balancing function


def imbalance(counts, ideal):
    """The load-balancing function S = sum_i |K_i - K*_i|.

    Equal to sum_i |c_i - {K*_i}| with c_i = K_i - floor(K*_i) and {.} the
    fractional part, which is what the paper's proof of Theorem 2 computes.

    Parameters
    ----------
    counts : (E,) array_like of int
    ideal : (E,) array_like of float

    Returns
    -------
    float
    """
    counts = np.asarray(counts, dtype=np.float64)
    ideal = np.asarray(ideal, dtype=np.float64)
    if counts.shape != ideal.shape:
        raise ValueError(f"counts {counts.shape} and ideal {ideal.shape} differ in shape")
    return float(np.abs(counts - ideal).sum())


def ideal_counts(ideal, *, robots=None):
    """The ideal configuration of Definition 2.

    Every cell gets floor(K*_i); the beta = K - sum_i floor(K*_i) cells with
    the largest fractional parts get one more (ties go to the lower index;
    S is the same for any tie-break).

    Parameters
    ----------
    ideal : (E,) array_like of float
        Ideal shares K*_i, summing to K.
    robots : int, optional
        K; by default the rounded sum of `ideal`.

    Returns
    -------
    counts : (E,) ndarray of int64

    Examples
    --------
    >>> ideal_counts([1.25, 2.5, 1.25])
    array([1, 3, 1])
    """
    ideal = _ideal(ideal)
    robots, floors, beta = _robots(ideal, robots)
    fractions = ideal - floors
    top = np.argsort(-fractions, kind="stable")[:beta]
    counts = floors.copy()
    counts[top] += 1
    return counts


def ideal_imbalance(ideal, *, robots=None):
    """S_p: the load-balancing function of the ideal configuration."""
    return imbalance(ideal_counts(ideal, robots=robots), ideal)


def s2(ideal, *, robots=None):
    """S_2 = min(E - S_1, S_1) of Theorem 2, S_1 the sum of fractional parts.

    S_1 equals the integer beta = K - sum_i floor(K*_i) (up to rounding), so
    S_2 = min(alpha, beta) is an integer: the number of extra robots that a
    configuration of Theorem 1 can misplace.
    """
    ideal = _ideal(ideal)
    _, _, beta = _robots(ideal, robots)
    return int(min(ideal.size - beta, beta))


def theorem2_bound(ideal, *, robots=None, corrected=True):
    """Upper bound of Theorem 2 on S_f for configurations of Theorem 1.

    With the fractional parts sorted, f_(1) <= ... <= f_(E), the corrected
    bound is

        S_p + 2 * sum_{k=1..S_2} (f_(E+1-k) - f_(k))  (< S_p + 2 S_2 if S_2 > 0),

    and it is attained: the configuration that gives the extra robots to
    the cells of smallest fractional part reaches it.  The paper states
    S_p + S_2, which misses the factor 2 (moving an extra robot from a
    fraction f_a to a fraction f_b changes S by 2 (f_a - f_b)); for
    fractions (0.1, 0.9) and one extra robot, S_p = 0.2, the worst S_f is
    1.8, and S_p + S_2 = 1.2.

    Parameters
    ----------
    ideal : (E,) array_like of float
    robots : int, optional
    corrected : bool, optional
        If False, return the paper's S_p + S_2 (not a valid bound).

    Returns
    -------
    float
    """
    ideal = _ideal(ideal)
    robots, floors, beta = _robots(ideal, robots)
    sp = ideal_imbalance(ideal, robots=robots)
    k = min(ideal.size - beta, beta)
    if not corrected:
        return sp + k
    fractions = np.sort(ideal - floors)
    return float(sp + 2.0 * (fractions[::-1][:k] - fractions[:k]).sum())


# --------------------------------------------------------------------------
# The ideal phase


def _flood_cost(net):
    """(rounds, messages) for every cell to learn one record from every cell.

    Each cell sends each record once to each neighbour: 2 M messages per
    record, E records; the last record arrives after diameter rounds.
    """
    n = net.n_cells
    if n == 1:
        return 0, 0
    hops = _hops(net)
    return int(hops.max()), int(n * net.src.size)


def _hops(net):
    n = net.n_cells
    adjacency = csr_matrix((np.ones(net.src.size), (net.src, net.dst)), shape=(n, n))
    return shortest_path(adjacency, unweighted=True, directed=False)


def ideal_phase(ideal, graph, counts, *, start_round=0):
    """Move the extra robots to the cells of Definition 2 (distributed).

    What each cell knows: its own K*_i (so floor and fractional part), its
    count and its neighbours.  Whether it belongs to the beta cells with the
    largest fractional parts is global knowledge, so the phase starts with a
    flood: every cell sends a record (its id, fractional part, count and
    neighbour list) that every cell forwards once to each neighbour.  After
    D rounds (D the graph's diameter) every cell knows all records, hence
    beta, the targets of Definition 2 (ties to the lower id) and the graph,
    and computes the same plan: the surplus robots are assigned to the
    deficit cells at minimum total hop distance (an optimal assignment),
    each along a shortest path.  Then every robot in transit moves one cell
    per round (a relay); each hop is one transfer between adjacent cells.

    Parameters
    ----------
    ideal : (E,) array_like of float
        Ideal shares K*_i, summing to K.
    graph : networkx.Graph
        Cell adjacency on 0..E-1, connected.
    counts : (E,) array_like of int
        Current counts (any, e.g. Algorithm 2's output), summing to K.
    start_round : int, optional
        Number of the round before this phase, for the transfer records.

    Returns
    -------
    PassingResult
        Final counts equal :func:`ideal_counts`; history has D flat rows
        (the flood) and then one row per relay round; rounds = D + the
        longest path; messages = the flood's E * 2M records.

    Notes
    -----
    Counts never go negative: a cell sends only surplus robots it holds or
    robots in transit through it.  A cell may pass several robots in one
    round here.  Costs O(E (E + M)) for the distances plus the assignment of
    the surplus robots, O(s^3) for s surplus robots.
    """
    ideal = _ideal(ideal)
    n = ideal.size
    counts = _counts(counts, n)
    net = _network(graph, n)
    robots = int(counts.sum())
    target = ideal_counts(ideal, robots=robots)
    flood_rounds, messages = _flood_cost(net)
    k = counts.copy()
    history = [k.copy() for _ in range(flood_rounds + 1)]
    surplus = np.repeat(np.arange(n), np.maximum(k - target, 0))
    deficit = np.repeat(np.arange(n), np.maximum(target - k, 0))
    paths = []
    if surplus.size:
        hops, predecessors = shortest_path(
            csr_matrix((np.ones(net.src.size), (net.src, net.dst)), shape=(n, n)),
            unweighted=True, directed=False, return_predecessors=True,
        )
        from scipy.optimize import linear_sum_assignment  # 0.3 s to import; only the ideal method needs it

        rows, cols = linear_sum_assignment(hops[np.ix_(surplus, deficit)])
        for a, b in zip(surplus[rows], deficit[cols]):
            path = [int(b)]
            while path[-1] != a:
                path.append(int(predecessors[a, path[-1]]))
            paths.append(path[::-1])
    longest = max((len(p) - 1 for p in paths), default=0)
    transfers = []
    for step in range(1, longest + 1):
        moves = sorted((p[step - 1], p[step]) for p in paths if len(p) > step)
        for a, b in moves:
            k[a] -= 1
            k[b] += 1
            transfers.append((start_round + flood_rounds + step, a, b))
        history.append(k.copy())
    return PassingResult(k, np.array(history, dtype=np.int64), tuple(transfers),
                         flood_rounds + longest, messages, is_balanced(k, ideal))


# --------------------------------------------------------------------------
# The whole allocation


def allocate(masses: ArrayLike, graph: nx.Graph, initial: ArrayLike, *, method: str = "paper",
             rounds1: int = 100_000, tol: float = 1e-12, rounds2: int = 80, max_rounds2: int = 100_000,
             rng: RngLike = None) -> Allocation:
    """Allocate the robots to the cells: Algorithm 1, the clamp, Algorithm 2.

    Parameters
    ----------
    masses : (E,) array_like of float
        Cell masses e_i > 0 (a zero mass is a BalanceError).
    graph : networkx.Graph
        Cell adjacency on the nodes 0..E-1; must be connected.
    initial : (E,) array_like of int
        Initial robot counts, summing to K >= E.
    method : {"paper", "ideal"}, optional
        ``"paper"``: Algorithms 1 and 2 (Algorithm 2 runs `rounds2` rounds
        and then until Theorem 1 holds); the final configuration satisfies
        Theorem 1 and the corrected Theorem 2 bound, but need not be the
        ideal one.  ``"ideal"``: the same, then :func:`ideal_phase`, which
        ends in the ideal configuration of Definition 2 (S_f = S_p).
    rounds1, tol : optional
        Round limit and stopping tolerance of :func:`algorithm1`.
    rounds2, max_rounds2 : int, optional
        Rounds and hard cap of :func:`algorithm2`.
    rng : None, int or numpy.random.Generator, optional
        Source of all tie-breaks (the same seed gives the same result).

    Returns
    -------
    Allocation

    Raises
    ------
    BalanceError
        If K < E, a mass is zero, or the graph is disconnected.

    Notes
    -----
    The ``"clamp"`` phase is computed centrally; its reported cost is that
    of a flood of the E consensus values (diameter rounds, E * 2M
    messages), after which each cell could solve the same water-filling.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    rng = np.random.default_rng(rng)
    masses = _masses(masses)
    n = masses.size
    initial = _counts(initial, n, name="initial")
    net = _network(graph, n)
    robots = int(initial.sum())
    if robots < n:
        raise BalanceError(
            f"{robots} robots for {n} cells: need at least one robot per cell; "
            f"add {n - robots} robots or merge cells"
        )
    first = algorithm1(masses, graph, initial, rounds=rounds1, tol=tol, rng=rng)
    ideal = clamp_ideal(first.ideal, robots)
    clamp_rounds, clamp_messages = _flood_cost(net)
    second = algorithm2(ideal, graph, initial, rounds=rounds2, until_balanced=True,
                        max_rounds=max_rounds2, rng=rng)
    history, transfers, final = second.history, second.transfers, second.final
    ideal_rounds = ideal_messages = 0
    if method == "ideal":
        third = ideal_phase(ideal, graph, final, start_round=second.rounds)
        history = np.concatenate([history, third.history[1:]])
        transfers = transfers + third.transfers
        final = third.final
        ideal_rounds, ideal_messages = third.rounds, third.messages
    return Allocation(
        robots=robots,
        method=method,
        masses=masses,
        consensus=first.ideal,
        converged=first.converged,
        ideal=ideal,
        initial=initial,
        final=final,
        S_final=imbalance(final, ideal),
        S_ideal=ideal_imbalance(ideal, robots=robots),
        S2=s2(ideal, robots=robots),
        bound=theorem2_bound(ideal, robots=robots),
        rounds={"algorithm1": first.rounds, "clamp": clamp_rounds,
                "algorithm2": second.rounds, "ideal": ideal_rounds},
        messages={"algorithm1": first.messages, "clamp": clamp_messages,
                  "algorithm2": second.messages, "ideal": ideal_messages},
        history=history,
        consensus_history=first.history,
        transfers=transfers,
    )


# --------------------------------------------------------------------------
# JSON


def split_robots(robots: int, masses: ArrayLike) -> np.ndarray:
    """Robots per free component, in proportion to their masses (largest
    remainder): at least one each if there are enough robots, else the
    lightest may get none.

    Parameters
    ----------
    robots : int
    masses : (C,) array_like of float
        The components' density masses.

    Returns
    -------
    (C,) ndarray of int
        Counts summing to ``robots``.
    """
    masses = np.asarray(masses, float)
    n = masses.size
    spare = robots - n if robots >= n else robots
    share = (robots >= n) + spare * masses / masses.sum()
    counts = np.floor(share).astype(int)
    counts[np.argsort(-(share - counts), kind="stable")[:robots - counts.sum()]] += 1
    return counts


def allocate_parts(masses: ArrayLike, graph: nx.Graph, initial: ArrayLike,
                   parts: Sequence[Sequence[int] | np.ndarray], *,
                   method: str = "paper", rounds2: int = 80, rng: RngLike = None) -> Allocation:
    """:func:`allocate` on each part of a cell graph that robots never
    cross (the free components), as one :class:`Allocation`.

    Parameters
    ----------
    masses : (E,) array_like of float
    graph : networkx.Graph
        Cell adjacency on the nodes 0..E-1; no edge joins two parts.
    initial : (E,) array_like of int
    parts : list of sequences of int
        The cells of every part (together, every cell once).
    method, rounds2, rng
        As for :func:`allocate`; ``rng`` is shared by the parts, in order.

    Returns
    -------
    Allocation
        Cells by index; rounds are the longest part's, messages their sum.
    """
    masses, initial = np.asarray(masses, float), np.asarray(initial)
    rng = np.random.default_rng(rng)
    allocations = []
    for members in parts:
        members = sorted(int(c) for c in members)
        sub = nx.convert_node_labels_to_integers(graph.subgraph(members), ordering="sorted")
        allocations.append((members, allocate(masses[members], sub, initial[members], method=method,
                                              rounds2=rounds2, rng=rng)))
    return allocations[0][1] if len(allocations) == 1 else _combine(allocations, masses.size)


def _combine(allocations, n_cells):
    """One Allocation from those of several parts (cells by index)."""
    def gather(name):
        out = np.zeros(n_cells)
        for members, a in allocations:
            out[members] = getattr(a, name)
        return out

    def rows(name):
        longest = max(getattr(a, name).shape[0] for _, a in allocations)
        out = np.zeros((longest, n_cells))
        for members, a in allocations:
            h = getattr(a, name)
            out[:, members] = np.r_[h, np.repeat(h[-1:], longest - h.shape[0], axis=0)]
        return out

    first = allocations[0][1]
    return Allocation(
        robots=sum(a.robots for _, a in allocations), method=first.method,
        masses=gather("masses"), consensus=gather("consensus"),
        converged=all(a.converged for _, a in allocations), ideal=gather("ideal"),
        initial=gather("initial").astype(int), final=gather("final").astype(int),
        S_final=sum(a.S_final for _, a in allocations), S_ideal=sum(a.S_ideal for _, a in allocations),
        S2=sum(a.S2 for _, a in allocations), bound=sum(a.bound for _, a in allocations),
        rounds={k: max(a.rounds[k] for _, a in allocations) for k in first.rounds},
        messages={k: sum(a.messages[k] for _, a in allocations) for k in first.messages},
        history=rows("history"), consensus_history=rows("consensus_history"),
        transfers=tuple(sorted((r, members[i], members[j]) for members, a in allocations
                               for r, i, j in a.transfers)))


def _is_int(value):
    return isinstance(value, int) and not isinstance(value, bool)


def load_cell_graph(path):
    """Read cells and their adjacency from a JSON file.

    The file holds
    ``{"cells": [{"id": int, "mass": float, "initial": int}, ...],
    "adjacency": [[id, id], ...]}``.  Ids are arbitrary integers; cell k of
    the returned arrays is the k-th entry of ``"cells"``.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    ids : (E,) ndarray of int64
        The file's cell ids, in order (to map results back).
    masses : (E,) ndarray of float64
    initial : (E,) ndarray of int64
    graph : networkx.Graph
        On the nodes 0..E-1.

    Raises
    ------
    BalanceError
        If the file cannot be read or parsed, a key is missing, an id is
        duplicated or unknown, a mass is not positive, an initial count is
        negative or not an integer, or the graph is disconnected.
    """
    name = os.fspath(path)
    try:
        with open(name, encoding="utf-8") as handle:
            data = json.load(handle)
    except OSError as exc:
        raise BalanceError(f"cannot read cell graph {name!r}: {exc.strerror or exc}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise BalanceError(f"cell graph {name!r} is not valid JSON: {exc}") from None
    where = f"cell graph {name!r}"
    if not isinstance(data, dict):
        raise BalanceError(f"{where}: expected an object with keys 'cells' and 'adjacency'")
    for key in ("cells", "adjacency"):
        if key not in data:
            raise BalanceError(f"{where}: missing key {key!r}")
        if not isinstance(data[key], list):
            raise BalanceError(f"{where}: {key!r} must be a list")
    cells = data["cells"]
    if not cells:
        raise BalanceError(f"{where}: 'cells' is empty")
    ids, masses, initial = [], [], []
    index = {}
    for k, cell in enumerate(cells):
        if not isinstance(cell, dict):
            raise BalanceError(f"{where}: cells[{k}] must be an object")
        for key in ("id", "mass", "initial"):
            if key not in cell:
                raise BalanceError(f"{where}: cells[{k}] is missing key {key!r}")
        cid, mass, count = cell["id"], cell["mass"], cell["initial"]
        if not _is_int(cid):
            raise BalanceError(f"{where}: cells[{k}] id must be an integer, got {cid!r}")
        if cid in index:
            raise BalanceError(f"{where}: duplicate cell id {cid} (cells[{index[cid]}] and cells[{k}])")
        if isinstance(mass, bool) or not isinstance(mass, (int, float)) or not math.isfinite(mass) \
                or mass <= 0:
            raise BalanceError(f"{where}: cell {cid} has mass {mass!r}; masses must be positive numbers")
        if isinstance(count, float) and count.is_integer():
            count = int(count)
        if not _is_int(count) or count < 0:
            raise BalanceError(
                f"{where}: cell {cid} has initial count {count!r}; "
                "initial counts must be non-negative integers"
            )
        index[cid] = k
        ids.append(cid)
        masses.append(float(mass))
        initial.append(count)
    graph = nx.Graph()
    graph.add_nodes_from(range(len(ids)))
    for k, pair in enumerate(data["adjacency"]):
        if not isinstance(pair, list) or len(pair) != 2 or not all(map(_is_int, pair)):
            raise BalanceError(f"{where}: adjacency[{k}] must be a pair of cell ids, got {pair!r}")
        a, b = pair
        for cid in (a, b):
            if cid not in index:
                raise BalanceError(f"{where}: adjacency[{k}] names unknown cell id {cid}")
        if a == b:
            raise BalanceError(f"{where}: adjacency[{k}] joins cell {a} to itself")
        graph.add_edge(index[a], index[b])
    if len(ids) > 1 and not nx.is_connected(graph):
        parts = sorted((sorted(ids[i] for i in c) for c in nx.connected_components(graph)),
                       key=lambda c: c[0])
        shown = "; ".join(str(c[:5])[1:-1] + (", ..." if len(c) > 5 else "") for c in parts[:4])
        raise BalanceError(
            f"{where}: the cell graph is disconnected ({len(parts)} components, ids {shown}); "
            "robots cannot move between components"
        )
    return (np.array(ids, dtype=np.int64), np.array(masses, dtype=np.float64),
            np.array(initial, dtype=np.int64), graph)


def allocation_to_dict(alloc, ids):
    """A JSON-ready dict of an allocation, with the file's cell ids.

    Parameters
    ----------
    alloc : Allocation
    ids : (E,) sequence of int
        Cell ids, as returned by :func:`load_cell_graph`.

    Returns
    -------
    dict
        ``{"robots", "method", "cells": [{"id", "mass", "ideal", "initial",
        "final"}], "S_final", "S_ideal", "S2", "rounds": {"algorithm1",
        "clamp", "algorithm2", "ideal"}, "messages": {same keys}, "bound",
        "converged", "transfers": [{"round", "from", "to"}]}``, plain Python
        numbers only.
    """
    ids = [int(i) for i in ids]
    if len(ids) != alloc.masses.size:
        raise ValueError(f"got {len(ids)} ids for {alloc.masses.size} cells")
    cells = [
        {"id": ids[k], "mass": float(alloc.masses[k]), "ideal": float(alloc.ideal[k]),
         "initial": int(alloc.initial[k]), "final": int(alloc.final[k])}
        for k in range(len(ids))
    ]
    return {
        "robots": int(alloc.robots),
        "method": alloc.method,
        "cells": cells,
        "S_final": float(alloc.S_final),
        "S_ideal": float(alloc.S_ideal),
        "S2": int(alloc.S2),
        "rounds": {key: int(value) for key, value in alloc.rounds.items()},
        "messages": {key: int(value) for key, value in alloc.messages.items()},
        "bound": float(alloc.bound),
        "converged": bool(alloc.converged),
        "transfers": [{"round": int(r), "from": ids[a], "to": ids[b]} for r, a, b in alloc.transfers],
    }
