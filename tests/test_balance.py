"""Tests of gvgraster.balance: Algorithms 1 and 2, the clamp, the ideal phase.

References here are written independently of the code under test: the
water-filling clamp by bisection, Definition 2 by sorting, S by its formula,
Theorem 1 and 2 by enumerating configurations, the replay of transfers by
hand.
"""

import dataclasses
import itertools
import json
import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gvgraster import balance as bal
from gvgraster.exceptions import BalanceError

# The paper's table (Section V): its K* with K = 20 robots.
PAPER_K_STAR = np.array([2.33, 3.39, 1.20, 1.12, 1.41, 1.57, 0.50, 4.77, 3.70])
PAPER_IDEAL = np.array([2, 3, 1, 1, 1, 2, 1, 5, 4])
PAPER_GRAPHS = {
    "path": nx.path_graph(9),
    "cycle": nx.cycle_graph(9),
    "tree": nx.random_labeled_tree(9, seed=4),
    "complete": nx.complete_graph(9),
}


# --------------------------------------------------------------------------
# Independent references


def ref_water_fill(shares, robots):
    """max(1, lam * s_i) summing to robots, by bisection on lam."""
    lo, hi = 0.0, robots / shares.min() + 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if np.maximum(1.0, mid * shares).sum() > robots:
            hi = mid
        else:
            lo = mid
    return np.maximum(1.0, 0.5 * (lo + hi) * shares)


def ref_S(counts, ideal):
    return sum(abs(int(k) - float(s)) for k, s in zip(counts, ideal))


def ref_ideal(ideal, robots):
    """Definition 2: floors, plus one for the beta largest fractions."""
    floors = [math.floor(v) for v in ideal]
    beta = robots - sum(floors)
    order = sorted(range(len(ideal)), key=lambda i: -(ideal[i] - floors[i]))
    counts = list(floors)
    for i in order[:beta]:
        counts[i] += 1
    return counts


def ref_bound(ideal, robots):
    """The corrected Theorem 2 bound, from sorted fractional parts."""
    floors = [math.floor(v) for v in ideal]
    f = sorted(v - math.floor(v) for v in ideal)
    beta = robots - sum(floors)
    k = min(len(ideal) - beta, beta)
    sp = ref_S(ref_ideal(ideal, robots), ideal)
    return sp + 2 * sum(f[-1 - j] - f[j] for j in range(k))


def theorem1_holds(counts, ideal):
    c = [int(k) - math.floor(v) for k, v in zip(counts, ideal)]
    cbar = sum(c) / len(c)
    return all(ci in (math.floor(cbar), math.ceil(cbar)) for ci in c)


def replay(initial, transfers, n_rounds):
    """Counts after every round, from the transfer list alone."""
    counts = [int(v) for v in initial]
    rows = [list(counts)]
    by_round = {}
    for r, a, b in transfers:
        by_round.setdefault(r, []).append((a, b))
    for r in range(1, n_rounds + 1):
        for a, b in by_round.pop(r, []):
            counts[a] -= 1
            counts[b] += 1
        rows.append(list(counts))
    assert not by_round, f"transfers outside rounds 1..{n_rounds}: {sorted(by_round)}"
    return np.array(rows)


def random_connected_graph(n, rng):
    """A random tree plus a few random chords."""
    graph = nx.Graph()
    graph.add_nodes_from(range(n))
    for i in range(1, n):
        graph.add_edge(i, int(rng.integers(i)))
    for _ in range(int(rng.integers(0, n))):
        a, b = (int(v) for v in rng.integers(n, size=2))
        if a != b:
            graph.add_edge(a, b)
    return graph


def random_instance(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 13))
    graph = random_connected_graph(n, rng)
    masses = rng.lognormal(sigma=1.0, size=n)
    robots = int(rng.integers(n, 3 * n + 1))
    initial = rng.multinomial(robots, rng.dirichlet(np.ones(n)))
    return masses, graph, initial


def check_transfers(alloc_or_result, initial, graph, history, transfers, final):
    rows = replay(initial, transfers, len(history) - 1)
    np.testing.assert_array_equal(rows, history)
    np.testing.assert_array_equal(rows[-1], final)
    for r, a, b in transfers:
        assert graph.has_edge(a, b), f"transfer in round {r} between non-adjacent cells {a}, {b}"


# --------------------------------------------------------------------------
# The paper's table


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("name", list(PAPER_GRAPHS))
def test_paper_table(name, seed):
    graph = PAPER_GRAPHS[name]
    initial = np.random.default_rng(100 + seed).multinomial(20, np.ones(9) / 9)
    paper = bal.allocate(PAPER_K_STAR, graph, initial, method="paper", rng=seed)
    assert paper.final.sum() == 20
    assert (paper.final >= 1).all()
    assert theorem1_holds(paper.final, paper.ideal)
    c = paper.final - np.floor(paper.ideal)
    assert set(c.tolist()) <= {0, 1}
    assert ref_S(paper.final, paper.ideal) <= ref_bound(paper.ideal, 20) + 1e-9
    ideal = bal.allocate(PAPER_K_STAR, graph, initial, method="ideal", rng=seed)
    np.testing.assert_array_equal(ideal.final, PAPER_IDEAL)


def test_paper_table_clamp_keeps_the_expected_ideal_configuration():
    # K* = 20 e_i / 19.99 puts cell 7 at 0.50025 < 1; the water-filled shares
    # still give Definition 2's (2, 3, 1, 1, 1, 2, 1, 5, 4).
    shares = 20 * PAPER_K_STAR / PAPER_K_STAR.sum()
    clamped = bal.clamp_ideal(shares, 20)
    np.testing.assert_allclose(clamped, ref_water_fill(shares, 20), rtol=1e-12)
    assert clamped[6] == 1.0
    assert ref_ideal(clamped, 20) == PAPER_IDEAL.tolist()
    np.testing.assert_array_equal(bal.ideal_counts(clamped, robots=20), PAPER_IDEAL)


def test_paper_final_counts_are_within_theorem2_but_not_ideal():
    # The paper's published final counts satisfy Theorem 1 but misplace an
    # extra robot (cell 1 instead of cell 9).
    published = np.array([3, 3, 1, 1, 1, 2, 1, 5, 3])
    ideal = bal.clamp_ideal(20 * PAPER_K_STAR / PAPER_K_STAR.sum(), 20)
    assert theorem1_holds(published, ideal)
    assert bal.imbalance(published, ideal) > bal.ideal_imbalance(ideal) + 0.1
    assert bal.imbalance(published, ideal) <= bal.theorem2_bound(ideal)


# --------------------------------------------------------------------------
# Algorithm 1


def test_algorithm1_two_cells_one_step_lands_on_the_share():
    graph = nx.path_graph(2)
    result = bal.algorithm1([1.0, 3.0], graph, [4, 0], rng=0)
    # delta = e_i e_j (x_i - x_j) / (e_i + e_j) = 1 * 3 * 4 / 4 = 3.
    np.testing.assert_allclose(result.history[1], [1.0, 3.0], rtol=0, atol=1e-15)
    assert result.rounds == 1
    assert result.converged
    np.testing.assert_allclose(result.ideal, [1.0, 3.0], atol=1e-15)


def test_algorithm1_three_cell_path_by_hand():
    # e = (1, 1, 2), K = (4, 0, 0) on the path 0-1-2, no ties anywhere:
    # round 1: 0 -> 1 by 1*1*(4-0)/2 = 2             -> (2, 2, 0)
    # round 2: 1 -> 2 by 1*2*(2-0)/3 = 4/3           -> (2, 2/3, 4/3)
    # round 3: 0 -> 1 by 1*1*(2-2/3)/2 = 2/3         -> (4/3, 4/3, 4/3)
    result = bal.algorithm1([1.0, 1.0, 2.0], nx.path_graph(3), [4, 0, 0], rng=0, rounds=3)
    expected = [[4, 0, 0], [2, 2, 0], [2, 2 / 3, 4 / 3], [4 / 3, 4 / 3, 4 / 3]]
    np.testing.assert_allclose(result.history, expected, atol=1e-15)
    full = bal.algorithm1([1.0, 1.0, 2.0], nx.path_graph(3), [4, 0, 0], rng=0)
    np.testing.assert_allclose(full.ideal, [1.0, 1.0, 2.0], rtol=1e-10)


def test_algorithm1_already_proportional_needs_no_round():
    result = bal.algorithm1([1.0, 2.0, 3.0], nx.complete_graph(3), [2, 4, 6], rng=0)
    assert result.rounds == 0 and result.messages == 0
    np.testing.assert_array_equal(result.history, [[2.0, 4.0, 6.0]])


def test_paper_literal_halving_does_not_conserve_robots():
    """Why Algorithm 1 deviates from line 6 of the paper (DESIGN.md item 1)."""
    e = np.array([1.0, 3.0])
    x = np.array([4.0, 0.0])  # K = (4, 0)
    dx = (x[0] - x[1]) / 2  # the paper: x_i -= dx, x_j += dx
    x = x - [dx, -dx]
    assert (e * x).sum() == 8.0  # 8 robots out of 4
    # The same happens over many rounds on a larger graph: the literal rule
    # converges to the plain mean load, shares e_i * mean(x), not K e_i / e.
    rng = np.random.default_rng(0)
    masses, graph, initial = random_instance(3)
    x = initial / masses
    edges = list(graph.edges())
    for _ in range(3000):
        i, j = edges[rng.integers(len(edges))]
        x[i] = x[j] = (x[i] + x[j]) / 2
    assert abs((masses * x).sum() - initial.sum()) > 0.1
    conserving = bal.algorithm1(masses, graph, initial, rng=0)
    assert abs(conserving.ideal.sum() - initial.sum()) < 1e-9


def test_algorithm1_conserves_and_converges_on_random_graphs():
    for seed in range(40):
        masses, graph, initial = random_instance(seed)
        result = bal.algorithm1(masses, graph, initial, rng=seed)
        total = initial.sum()
        assert np.abs(result.history.sum(axis=1) - total).max() < 1e-9, seed
        assert result.converged, seed
        np.testing.assert_allclose(result.ideal, total * masses / masses.sum(), rtol=1e-9)


def test_handshake_forms_a_matching_of_adjacent_decreasing_pairs():
    for seed in range(30):
        rng = np.random.default_rng(seed)
        n = int(rng.integers(2, 15))
        graph = random_connected_graph(n, rng)
        net = bal._network(graph, n)
        values = rng.integers(0, 4, size=n).astype(float)
        senders, receivers, _ = bal._handshake(values, net, rng, np.ones(n, bool), matching=True)
        cells = senders.tolist() + receivers.tolist()
        assert len(cells) == len(set(cells)), "a cell is in two pairs"
        for a, b in zip(senders, receivers):
            assert graph.has_edge(a, b) and values[a] > values[b]


# --------------------------------------------------------------------------
# Clamp


def test_clamp_matches_water_filling_on_random_shares():
    rng = np.random.default_rng(5)
    for _ in range(200):
        n = int(rng.integers(1, 12))
        robots = int(rng.integers(n, 3 * n + 1))
        shares = robots * rng.dirichlet(np.full(n, 0.5))
        shares = np.maximum(shares, 1e-6)
        shares *= robots / shares.sum()
        clamped = bal.clamp_ideal(shares, robots)
        assert (clamped >= 1).all()
        assert abs(clamped.sum() - robots) < 1e-8
        np.testing.assert_allclose(clamped, ref_water_fill(shares, robots), rtol=1e-9, atol=1e-9)


def test_clamp_leaves_large_shares_and_snaps_integers():
    np.testing.assert_array_equal(bal.clamp_ideal([2.5, 1.5, 2.0]), [2.5, 1.5, 2.0])
    np.testing.assert_array_equal(bal.clamp_ideal([2 - 1e-12, 2 + 1e-12]), [2.0, 2.0])


def test_clamp_refuses_too_few_robots():
    with pytest.raises(BalanceError, match="20 robots for 31 cells: need at least one robot per cell"):
        bal.clamp_ideal(np.full(31, 20 / 31), 20)


# --------------------------------------------------------------------------
# Theorem 2: the counterexample and an exhaustive check


def test_theorem2_counterexample():
    ideal = np.array([1.1, 1.9])  # fractions (0.1, 0.9), one extra robot
    assert bal.ideal_imbalance(ideal) == pytest.approx(0.2)
    assert bal.s2(ideal) == 1
    worst = ref_S([2, 1], ideal)
    assert worst == pytest.approx(1.8)
    assert theorem1_holds([2, 1], ideal)
    paper_bound = bal.theorem2_bound(ideal, corrected=False)
    assert paper_bound == pytest.approx(1.2)
    assert worst > paper_bound  # the paper's bound fails
    assert bal.theorem2_bound(ideal) == pytest.approx(1.8)  # the corrected one holds, tightly


def test_theorem2_exhaustive_on_small_instances():
    rng = np.random.default_rng(11)
    checked = above_paper = 0
    for n in range(2, 9):
        for _ in range(40):
            robots = int(rng.integers(n, 4 * n))
            ideal = robots * rng.dirichlet(np.ones(n))
            ideal = ref_water_fill(ideal, robots)
            floors = np.floor(ideal).astype(int)
            beta = robots - floors.sum()
            bound = bal.theorem2_bound(ideal, robots=robots)
            paper = bal.theorem2_bound(ideal, robots=robots, corrected=False)
            sp = bal.ideal_imbalance(ideal, robots=robots)
            assert sp == pytest.approx(ref_S(ref_ideal(ideal, robots), ideal), abs=1e-9)
            assert bal.s2(ideal, robots=robots) == min(n - beta, beta)
            values = []
            # Every configuration of Theorem 1: c_i in {0, 1}, beta ones.
            for ones in itertools.combinations(range(n), beta):
                counts = floors.copy()
                counts[list(ones)] += 1
                assert theorem1_holds(counts, ideal)
                values.append(ref_S(counts, ideal))
            checked += len(values)
            above_paper += sum(v > paper + 1e-12 for v in values)
            assert min(values) == pytest.approx(sp, abs=1e-9)
            assert max(values) <= bound + 1e-9
            assert max(values) == pytest.approx(bound, abs=1e-9)  # attained
            if min(n - beta, beta) > 0:
                assert bound < sp + 2 * min(n - beta, beta)
    assert checked > 2000
    assert above_paper > 0  # the uncorrected bound is violated somewhere


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.05, 10.0), min_size=1, max_size=8), st.integers(0, 12))
def test_ideal_counts_minimise_S_over_theorem1_configurations(weights, extra):
    weights = np.array(weights)
    robots = len(weights) + extra
    ideal = ref_water_fill(robots * weights / weights.sum(), robots)
    counts = bal.ideal_counts(ideal, robots=robots)
    assert counts.sum() == robots and theorem1_holds(counts, ideal)
    assert bal.imbalance(counts, ideal) == pytest.approx(ref_S(ref_ideal(ideal, robots), ideal), abs=1e-9)


# --------------------------------------------------------------------------
# Random instances, both methods


def test_random_instances_both_methods():
    reached = 0
    for seed in range(200):
        masses, graph, initial = random_instance(seed)
        before = (masses.copy(), initial.copy())
        robots = int(initial.sum())
        paper = bal.allocate(masses, graph, initial, method="paper", rng=seed)
        ideal = bal.allocate(masses, graph, initial, method="ideal", rng=seed)
        np.testing.assert_array_equal(masses, before[0])
        np.testing.assert_array_equal(initial, before[1])
        # Shares: water-filled K e_i / e.
        np.testing.assert_allclose(
            paper.ideal, ref_water_fill(robots * masses / masses.sum(), robots), rtol=1e-8)
        sp = ref_S(ref_ideal(paper.ideal, robots), paper.ideal)
        for alloc in (paper, ideal):
            assert alloc.final.sum() == robots and (alloc.final >= 1).all()
            assert theorem1_holds(alloc.final, alloc.ideal), seed
            assert (alloc.history.sum(axis=1) == robots).all()
            assert (alloc.history >= 0).all()
            assert np.abs(alloc.consensus_history.sum(axis=1) - robots).max() < 1e-9
            check_transfers(alloc, initial, graph, alloc.history, alloc.transfers, alloc.final)
            assert alloc.S_ideal == pytest.approx(sp, abs=1e-9)
        # Theorem 1 and the corrected Theorem 2 for the paper's method.
        s_f = ref_S(paper.final, paper.ideal)
        assert sp - 1e-9 <= s_f <= ref_bound(paper.ideal, robots) + 1e-9, seed
        assert paper.S_final == pytest.approx(s_f, abs=1e-9)
        reached += abs(s_f - sp) < 1e-9
        # The ideal method reaches Definition 2's configuration.
        assert ref_S(ideal.final, ideal.ideal) == pytest.approx(sp, abs=1e-9), seed
        # Same seed, same Algorithms 1 and 2: the ideal run extends the paper's.
        n2 = paper.rounds["algorithm2"]
        np.testing.assert_array_equal(ideal.history[: n2 + 1], paper.history)
    assert 0 < reached < 200  # the paper's method is not always ideal


def test_same_seed_same_result():
    masses, graph, initial = random_instance(7)
    a = bal.allocate(masses, graph, initial, method="ideal", rng=42)
    b = bal.allocate(masses, graph, initial, method="ideal", rng=np.random.default_rng(42))
    for field in dataclasses.fields(a):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y)
        else:
            assert x == y, field.name
    others = [bal.allocate(masses, graph, initial, rng=s).transfers for s in range(5)]
    assert len(set(others)) > 1  # the seed matters


def test_allocation_is_frozen():
    alloc = bal.allocate([1.0, 2.0], nx.path_graph(2), [3, 0], rng=0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        alloc.final = None


def test_single_cell():
    alloc = bal.allocate([2.0], nx.empty_graph(1), [5], method="ideal", rng=0)
    assert alloc.final.tolist() == [5] and alloc.S_final == 0.0 and alloc.transfers == ()


# --------------------------------------------------------------------------
# Algorithm 2 details


def test_algorithm2_runs_past_rounds_until_balanced():
    ideal = np.array([3.0, 3.0, 3.0, 3.0, 3.0, 3.0])
    graph = nx.path_graph(6)
    initial = [18, 0, 0, 0, 0, 0]
    result = bal.algorithm2(ideal, graph, initial, rounds=1, rng=0)
    assert result.rounds > 1 and result.balanced
    np.testing.assert_array_equal(result.final, [3] * 6)
    short = bal.algorithm2(ideal, graph, initial, rounds=1, until_balanced=False, rng=0)
    assert short.rounds == 1 and not short.balanced
    with pytest.raises(BalanceError, match="max_rounds=3"):
        bal.algorithm2(ideal, graph, initial, rounds=1, max_rounds=3, rng=0)


def test_algorithm2_one_round_by_hand():
    # c = (2, 0, -2) on the path 0-1-2: 0 offers to 1, 1 offers to 2; each
    # accepts its single offer; both pass one robot.
    result = bal.algorithm2([1.0, 2.0, 3.0], nx.path_graph(3), [3, 2, 1], rounds=1,
                            until_balanced=False, rng=0)
    assert result.transfers == ((1, 0, 1), (1, 1, 2))
    np.testing.assert_array_equal(result.final, [2, 2, 2])
    # Messages: 2 per edge (the c exchange) + 2 offers + 2 acceptances.
    assert result.messages == 4 + 2 + 2


def test_algorithm2_physical_never_passes_from_an_empty_cell():
    # Path A-D-C-B with K* = (1, 1, 3, 1) and all 6 robots in A:
    # c = (5, -1, -3, -1).  The empty cells D and B both offer to C in the
    # pseudo-code; when C accepts B, B passes a robot it does not have.
    graph = nx.Graph([(0, 1), (1, 2), (2, 3)])
    ideal = [1.0, 1.0, 3.0, 1.0]
    initial = [6, 0, 0, 0]
    literal_negative = 0
    for seed in range(20):
        literal = bal.algorithm2(ideal, graph, initial, physical=False, rng=seed)
        literal_negative += (literal.history < 0).any()
        physical = bal.algorithm2(ideal, graph, initial, rng=seed)
        assert (physical.history >= 0).all()
        assert physical.balanced and (physical.final >= 1).all()
    assert literal_negative > 0


def test_ideal_phase_from_any_configuration():
    ideal = np.array([1.4, 1.2, 1.9, 2.5])  # K = 7, beta = 1: cell 2 gets it
    graph = nx.path_graph(4)
    result = bal.ideal_phase(ideal, graph, [1, 1, 1, 4], start_round=10)
    np.testing.assert_array_equal(result.final, [1, 1, 2, 3])
    # Flood: diameter 3 rounds, 4 records x 2 x 3 edges; then one hop.
    assert result.rounds == 3 + 1
    assert result.messages == 4 * 6
    assert result.transfers == ((14, 3, 2),)
    # Two robots over three hops each.
    far = bal.ideal_phase(ideal, graph, [3, 1, 1, 2], start_round=0)
    np.testing.assert_array_equal(far.final, [1, 1, 2, 3])
    check_transfers(far, [3, 1, 1, 2], graph, far.history, far.transfers, far.final)
    assert far.rounds == 3 + 3


# --------------------------------------------------------------------------
# Errors


def test_too_few_robots():
    with pytest.raises(BalanceError, match="3 robots for 5 cells: need at least one robot per cell"):
        bal.allocate(np.ones(5), nx.path_graph(5), [1, 1, 1, 0, 0])


def test_disconnected_graph():
    graph = nx.Graph([(0, 1), (2, 3)])
    with pytest.raises(BalanceError, match="disconnected"):
        bal.allocate(np.ones(4), graph, [1, 1, 1, 1])


def test_zero_mass():
    with pytest.raises(BalanceError, match=r"cells \[1\] have mass 0"):
        bal.allocate([1.0, 0.0, 2.0], nx.path_graph(3), [1, 1, 1])


@pytest.mark.parametrize(
    "graph, initial, error, match",
    [
        (nx.path_graph(2), [1, 1, 1], ValueError, "nodes 0..2"),
        (nx.path_graph(3), [1, 1], ValueError, r"shape \(3,\)"),
        (nx.path_graph(3), [1, -1, 2], ValueError, "non-negative"),
        (nx.path_graph(3), [1, 1.5, 2], ValueError, "whole numbers"),
        (nx.DiGraph([(0, 1), (1, 2)]), [1, 1, 1], TypeError, "undirected"),
    ],
    ids=["wrong-nodes", "wrong-length", "negative", "fraction", "directed"],
)
def test_bad_arguments(graph, initial, error, match):
    masses = np.ones(3)
    with pytest.raises(error, match=match):
        bal.allocate(masses, graph, initial)


def test_unknown_method():
    with pytest.raises(ValueError, match="method must be one of"):
        bal.allocate([1.0, 1.0], nx.path_graph(2), [1, 1], method="best")


# --------------------------------------------------------------------------
# JSON


def write(tmp_path, data, name="cells.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def test_json_round_trip(tmp_path):
    data = {
        "cells": [{"id": 10, "mass": 1.0, "initial": 4}, {"id": -3, "mass": 3.0, "initial": 0},
                  {"id": 7, "mass": 2.0, "initial": 2}],
        "adjacency": [[10, -3], [-3, 7]],
    }
    ids, masses, initial, graph = bal.load_cell_graph(write(tmp_path, data))
    assert ids.tolist() == [10, -3, 7]
    assert masses.tolist() == [1.0, 3.0, 2.0] and initial.tolist() == [4, 0, 2]
    assert sorted(map(sorted, graph.edges())) == [[0, 1], [1, 2]]
    alloc = bal.allocate(masses, graph, initial, method="ideal", rng=0)
    out = bal.allocation_to_dict(alloc, ids)
    json.dumps(out)  # plain Python types only
    assert {"robots", "method", "cells", "S_final", "S_ideal", "S2", "rounds"} <= set(out)
    assert {"algorithm1", "algorithm2"} <= set(out["rounds"])
    assert out["robots"] == 6 and out["method"] == "ideal"
    assert [c["id"] for c in out["cells"]] == [10, -3, 7]
    assert set(out["cells"][0]) == {"id", "mass", "ideal", "initial", "final"}
    assert [c["final"] for c in out["cells"]] == alloc.final.tolist()
    assert sum(c["final"] for c in out["cells"]) == 6
    id_edges = {frozenset(p) for p in data["adjacency"]}
    for t in out["transfers"]:
        assert frozenset((t["from"], t["to"])) in id_edges


@pytest.mark.parametrize(
    "data, match",
    [
        ("{not json", "not valid JSON"),
        ({"adjacency": []}, "missing key 'cells'"),
        ({"cells": [{"id": 1, "mass": 1.0, "initial": 1}]}, "missing key 'adjacency'"),
        ({"cells": [], "adjacency": []}, "'cells' is empty"),
        ({"cells": [{"id": 1, "initial": 1}], "adjacency": []}, r"cells\[0\] is missing key 'mass'"),
        ({"cells": [{"id": 1, "mass": 1, "initial": 1}, {"id": 1, "mass": 1, "initial": 1}],
          "adjacency": [[1, 1]]}, "duplicate cell id 1"),
        ({"cells": [{"id": 1, "mass": 1, "initial": 1}, {"id": 2, "mass": 1, "initial": 1}],
          "adjacency": [[1, 5]]}, "unknown cell id 5"),
        ({"cells": [{"id": 1, "mass": 0, "initial": 1}], "adjacency": []}, "cell 1 has mass 0"),
        ({"cells": [{"id": 1, "mass": -2.0, "initial": 1}], "adjacency": []}, "masses must be positive"),
        ({"cells": [{"id": 1, "mass": 1.0, "initial": -1}], "adjacency": []}, "non-negative integers"),
        ({"cells": [{"id": 1, "mass": 1.0, "initial": 1.5}], "adjacency": []}, "initial count 1.5"),
        ({"cells": [{"id": "a", "mass": 1.0, "initial": 1}], "adjacency": []}, "id must be an integer"),
        ({"cells": [{"id": 1, "mass": 1, "initial": 1}, {"id": 2, "mass": 1, "initial": 1}],
          "adjacency": [[1, 1]]}, "joins cell 1 to itself"),
        ({"cells": [{"id": 1, "mass": 1, "initial": 1}, {"id": 2, "mass": 1, "initial": 1},
                    {"id": 3, "mass": 1, "initial": 1}], "adjacency": [[1, 2]]}, "disconnected"),
        ({"cells": [{"id": 1, "mass": 1, "initial": 1}], "adjacency": [[1]]}, "pair of cell ids"),
    ],
    ids=["json", "no-cells", "no-adjacency", "empty", "no-mass", "duplicate", "unknown-id",
         "zero-mass", "negative-mass", "negative-initial", "fractional-initial", "string-id",
         "self-loop", "disconnected", "bad-pair"],
)
def test_json_errors(tmp_path, data, match):
    with pytest.raises(BalanceError, match=match):
        bal.load_cell_graph(write(tmp_path, data))


def test_json_missing_file(tmp_path):
    with pytest.raises(BalanceError, match="cannot read cell graph"):
        bal.load_cell_graph(tmp_path / "absent.json")
