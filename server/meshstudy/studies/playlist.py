"""Per-participant playlists: which stimuli a participant rates, in which order, with the reference on which side.

Pure functions of the candidates, the order rules and a seed, so a stored seed reproduces a playlist exactly:

- a balanced subset (``subset_size``): the stimuli with the fewest assignments so far come first, ties drawn
  at random, so votes spread evenly over a large study ("votes still needed");
- ``repetitions`` copies of each;
- a seeded random order in which no two consecutive trials show the same model, whenever that is possible
  (when one model has more than half the trials it cannot be, and the fewest repeats are made);
- the reference side fixed or counterbalanced (half left, half right, in random order).
"""

from __future__ import annotations

import itertools
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from meshstudy.studies.protocol import Method, OrderRules


@dataclass(frozen=True)
class Candidate:
    """A stimulus that may be shown: ``reference_id`` is the mesh shown beside it (None: shown alone)."""

    stimulus_id: int
    model: str
    reference_id: int | None
    kind: str = "normal"  # 'normal', 'hidden_reference' or 'gold'


@dataclass(frozen=True)
class PlannedTrial:
    position: int
    phase: str  # 'practice' or 'trial'
    kind: str
    repetition: int
    stimulus_id: int
    reference_id: int | None
    reference_side: str  # 'left' or 'right'
    model: str


def session_rng(study_seed: int, session_seed: int) -> np.random.Generator:
    """The generator of one participant's playlist, from the study's and the session's stored seeds."""
    return np.random.default_rng([int(study_seed) & 0xFFFFFFFF, int(session_seed) & 0xFFFFFFFF])


def balanced_subset(
    candidates: Sequence[Candidate], k: int, votes: Mapping[int, int], rng: np.random.Generator
) -> list[Candidate]:
    """The ``k`` candidates with the fewest ``votes`` (by stimulus id; missing = 0), ties broken at random."""
    if k >= len(candidates):
        return list(candidates)
    tiebreak = rng.random(len(candidates))
    order = sorted(range(len(candidates)), key=lambda i: (votes.get(candidates[i].stimulus_id, 0), tiebreak[i]))
    chosen = sorted(order[:k])  # keep the given order; the shuffle comes later
    return [candidates[i] for i in chosen]


def spread_models(items: Sequence[Candidate], rng: np.random.Generator) -> list[Candidate]:
    """A random order of ``items`` with no two consecutive items of one model whenever that is possible.

    At each step an item is drawn at random among the models other than the previous one, keeping only draws
    after which the rest can still be arranged (the most frequent remaining model fits in the gaps). When no
    model but the previous one is left, it repeats (unavoidable).
    """
    remaining: dict[str, list[Candidate]] = {}
    for item in items:
        remaining.setdefault(item.model, []).append(item)
    for bucket in remaining.values():
        rng.shuffle(bucket)
    out: list[Candidate] = []
    previous: str | None = None
    while remaining:
        counts = {m: len(b) for m, b in remaining.items()}
        left = sum(counts.values())
        models = sorted(counts)
        weights = np.array([counts[m] for m in models], dtype=float)
        draw_order = [models[i] for i in rng.choice(len(models), size=len(models), replace=False, p=weights / left)]
        choice = None
        for m in draw_order:
            if m == previous:
                continue
            rest = dict(counts)
            rest[m] -= 1
            if _feasible(rest, m, left - 1):
                choice = m
                break
        if choice is None:  # nothing keeps the rest feasible: take the most frequent other model, else repeat
            others = [m for m in models if m != previous]
            choice = max(others, key=lambda m: counts[m]) if others else previous
        assert choice is not None
        out.append(remaining[choice].pop())
        if not remaining[choice]:
            del remaining[choice]
        previous = choice
    return out


def _feasible(counts: Mapping[str, int], previous: str, length: int) -> bool:
    """Can ``length`` items with these counts be ordered without repeats, the first differing from ``previous``?"""
    if length == 0:
        return True
    for model, c in counts.items():
        limit = length // 2 if model == previous else (length + 1) // 2
        if c > limit:
            return False
    return True


def reference_sides(n: int, method: Method, rng: np.random.Generator) -> list[str]:
    """Side of the reference for ``n`` trials: fixed, or half left and half right in random order."""
    if method.reference_side != "counterbalanced":
        return [method.reference_side] * n
    sides = ["left"] * ((n + 1) // 2) + ["right"] * (n // 2)
    perm = rng.permutation(n)
    return [sides[i] for i in perm]


def build_playlist(
    *,
    trials: Sequence[Candidate],
    order: OrderRules,
    method: Method,
    session_seed: int,
    practice: Sequence[Candidate] = (),
    always: Sequence[Candidate] = (),
    votes: Mapping[int, int] | None = None,
) -> list[PlannedTrial]:
    """A participant's whole playlist: ``practice`` first (in the given order), then the trials.

    ``trials`` are the study's candidates (a balanced subset of them when ``order.subset_size`` is set),
    ``always`` are added to every playlist whatever the subset (gold pairs, hidden references), ``votes`` is
    the number of assignments so far per stimulus id. The inputs are not modified.
    """
    rng = session_rng(order.seed, session_seed)
    selected = list(trials)
    if order.subset_size is not None:
        selected = balanced_subset(selected, order.subset_size, votes or {}, rng)
    pool = [(c, rep) for rep in range(order.repetitions) for c in [*selected, *always]]
    if order.shuffle:
        perm = rng.permutation(len(pool))
        pool = [pool[i] for i in perm]
    if order.avoid_consecutive_model and order.shuffle:
        # spread by model; keep each item's repetition index with it
        by_identity: dict[int, list[int]] = {}
        for c, rep in pool:
            by_identity.setdefault(id(c), []).append(rep)
        arranged = spread_models([c for c, _ in pool], rng)
        pool = [(c, by_identity[id(c)].pop()) for c in arranged]
    sides = reference_sides(len(practice) + len(pool), method, rng)
    out: list[PlannedTrial] = []
    for phase, seq in (("practice", [(c, 0) for c in practice]), ("trial", pool)):
        for c, rep in seq:
            pos = len(out)
            out.append(PlannedTrial(pos, phase, c.kind, rep, c.stimulus_id, c.reference_id, sides[pos], c.model))
    return out


def model_runs(playlist: Sequence[PlannedTrial]) -> int:
    """Number of adjacent trial pairs (phase 'trial') showing the same model."""
    seq = [t.model for t in playlist if t.phase == "trial"]
    return sum(a == b for a, b in itertools.pairwise(seq))


def min_possible_runs(models: Sequence[str]) -> int:
    """The fewest adjacent same-model pairs any order of ``models`` can have: max(0, 2*max - n - 1)."""
    if not models:
        return 0
    top = max(Counter(models).values())
    return max(0, 2 * top - len(models) - 1)
