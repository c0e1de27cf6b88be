"""Measure the load balancer on random instances (numbers for docs/balance.md).

    python tools/measure_balance.py [--instances 1000] [--seed 0]

For every instance: a random connected cell graph (a random tree on E cells,
E uniform in 2..20, plus up to E random chords), lognormal masses
(sigma = 1), K uniform in E..3E robots, initial counts multinomial with
Dirichlet(1) proportions.  Each instance is balanced with both methods and
the same seed.  "Reaches S_p" means |S_f - S_p| < 1e-9 at the end (the
paper's 80 rounds of Algorithm 2, continued until Theorem 1 holds).

It also runs the paper's table (its K* as masses, 20 robots) on a path, a
cycle, a random tree and the complete graph, 200 seeds each, with random
initial counts.
"""

import argparse
import sys

import networkx as nx
import numpy as np

from gvgraster import balance as bal

PAPER_K_STAR = np.array([2.33, 3.39, 1.20, 1.12, 1.41, 1.57, 0.50, 4.77, 3.70])


def random_connected_graph(n, rng):
    graph = nx.Graph()
    graph.add_nodes_from(range(n))
    for i in range(1, n):
        graph.add_edge(i, int(rng.integers(i)))
    for _ in range(int(rng.integers(0, n + 1))):
        a, b = (int(v) for v in rng.integers(n, size=2))
        if a != b:
            graph.add_edge(a, b)
    return graph


def summary(values):
    values = np.asarray(values)
    return f"median {np.median(values):.0f}, 90% {np.percentile(values, 90):.0f}, max {values.max():.0f}"


def random_instances(count, seed):
    rng = np.random.default_rng(seed)
    reached = nontrivial = reached_nontrivial = balanced80 = literal_negative = converged = 0
    reached_first = 0
    excess, excess_bound = [], []
    rounds = {key: [] for key in ("algorithm1", "clamp", "algorithm2", "ideal")}
    messages = {key: [] for key in ("algorithm1", "clamp", "algorithm2", "ideal")}
    hops = []
    sizes = []
    for k in range(count):
        n = int(rng.integers(2, 21))
        graph = random_connected_graph(n, rng)
        masses = rng.lognormal(sigma=1.0, size=n)
        robots = int(rng.integers(n, 3 * n + 1))
        initial = rng.multinomial(robots, rng.dirichlet(np.ones(n)))
        paper = bal.allocate(masses, graph, initial, method="paper", rng=k)
        ideal = bal.allocate(masses, graph, initial, method="ideal", rng=k)
        assert abs(ideal.S_final - ideal.S_ideal) < 1e-9
        sizes.append(n)
        converged += paper.converged
        hit = abs(paper.S_final - paper.S_ideal) < 1e-9
        reached += hit
        if paper.S2 > 0:
            nontrivial += 1
            reached_nontrivial += hit
            excess.append(paper.S_final - paper.S_ideal)
            excess_bound.append(paper.bound - paper.S_ideal)
        balanced80 += bal.is_balanced(paper.history[min(80, len(paper.history) - 1)], paper.ideal)
        early = bal.algorithm2(paper.ideal, graph, initial, rounds=0, rng=k)
        reached_first += abs(bal.imbalance(early.final, paper.ideal) - paper.S_ideal) < 1e-9
        literal = bal.algorithm2(paper.ideal, graph, initial, physical=False, rng=k)
        literal_negative += bool((literal.history < 0).any())
        for key in rounds:
            rounds[key].append(ideal.rounds[key])
            messages[key].append(ideal.messages[key])
        hops.append(len(ideal.transfers) - len(paper.transfers))
    print(f"random instances: {count} (E in 2..20, median E {np.median(sizes):.0f})")
    print(f"  paper's method reaches S_p: {reached}/{count} = {reached / count:.1%}")
    print(f"  ... among instances with S_2 > 0 (where misplacing is possible): "
          f"{reached_nontrivial}/{nontrivial} = {reached_nontrivial / nontrivial:.1%}")
    print(f"  ... if Algorithm 2 stops at its first balanced round instead of running 80: "
          f"{reached_first}/{count} = {reached_first / count:.1%}")
    print(f"  S_f - S_p when S_2 > 0: mean {np.mean(excess):.3f}, max {np.max(excess):.3f}; "
          f"mean of (S_f - S_p) / (bound - S_p) {np.mean(np.divide(excess, excess_bound)):.2f}")
    print(f"  Algorithm 1 met tol=1e-12 within its round limit: {converged}/{count}")
    print(f"  balanced (Theorem 1) after the paper's 80 rounds: {balanced80}/{count}")
    print(f"  pseudo-code verbatim (physical=False) passes from an empty cell: "
          f"{literal_negative}/{count} = {literal_negative / count:.1%}")
    for key in rounds:
        print(f"  rounds {key:10s}: {summary(rounds[key])};  messages: {summary(messages[key])}")
    print(f"  extra transfers of the ideal phase: {summary(hops)}")


def paper_table(seeds):
    print(f"paper's table (K* as masses, 20 robots), {seeds} seeds per graph:")
    graphs = {
        "path": nx.path_graph(9),
        "cycle": nx.cycle_graph(9),
        "tree": nx.random_labeled_tree(9, seed=4),
        "complete": nx.complete_graph(9),
    }
    for name, graph in graphs.items():
        reached = 0
        rounds1, messages_paper, messages_ideal, rounds_ideal = [], [], [], []
        for seed in range(seeds):
            initial = np.random.default_rng(1000 + seed).multinomial(20, np.ones(9) / 9)
            paper = bal.allocate(PAPER_K_STAR, graph, initial, method="paper", rng=seed)
            ideal = bal.allocate(PAPER_K_STAR, graph, initial, method="ideal", rng=seed)
            assert ideal.final.tolist() == [2, 3, 1, 1, 1, 2, 1, 5, 4]
            reached += abs(paper.S_final - paper.S_ideal) < 1e-9
            rounds1.append(paper.rounds["algorithm1"])
            rounds_ideal.append(ideal.rounds["ideal"])
            messages_paper.append(sum(paper.messages.values()))
            messages_ideal.append(sum(ideal.messages.values()))
        print(f"  {name:8s}: reaches S_p {reached}/{seeds} = {reached / seeds:.1%}; "
              f"Algorithm 1 rounds {summary(rounds1)}; ideal-phase rounds {summary(rounds_ideal)}; "
              f"total messages paper {np.median(messages_paper):.0f}, "
              f"ideal {np.median(messages_ideal):.0f} (medians)")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instances", type=int, default=1000)
    parser.add_argument("--seeds", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    random_instances(args.instances, args.seed)
    paper_table(args.seeds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
