"""Playlist rules: seeded and reproducible, no two consecutive trials of one model when possible, balanced subsets."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from meshstudy.studies.playlist import (
    Candidate,
    balanced_subset,
    build_playlist,
    min_possible_runs,
    model_runs,
    reference_sides,
    spread_models,
)
from meshstudy.studies.protocol import Method, OrderRules


def cands(per_model: dict[str, int]) -> list[Candidate]:
    out, sid = [], 0
    for model, n in per_model.items():
        for _ in range(n):
            sid += 1
            out.append(Candidate(sid, model, 1000 + len(model), "normal"))
    return out


def test_same_seed_same_playlist_other_seed_other_order() -> None:
    c = cands({"king": 7, "horse": 7})
    a = build_playlist(trials=c, order=OrderRules(seed=3), method=Method(), session_seed=42)
    b = build_playlist(trials=c, order=OrderRules(seed=3), method=Method(), session_seed=42)
    other = build_playlist(trials=c, order=OrderRules(seed=3), method=Method(), session_seed=43)
    assert a == b
    assert [t.stimulus_id for t in a] != [t.stimulus_id for t in other]
    assert sorted(t.stimulus_id for t in a) == sorted(x.stimulus_id for x in c)  # a permutation: nothing lost


@pytest.mark.parametrize("counts", [{"a": 7, "b": 7}, {"a": 10, "b": 5, "c": 5}, {"a": 3, "b": 1, "c": 1, "d": 1},
                                    {"a": 8, "b": 3}, {"a": 1}, {"a": 5, "b": 6}])
def test_no_consecutive_model_whenever_possible(counts: dict[str, int]) -> None:
    c = cands(counts)
    models = [x.model for x in c]
    for seed in range(40):
        p = build_playlist(trials=c, order=OrderRules(), method=Method(), session_seed=seed)
        assert model_runs(p) == min_possible_runs(models), (seed, [t.model for t in p])


def test_min_possible_runs() -> None:
    assert min_possible_runs(["a", "b", "a"]) == 0
    assert min_possible_runs(["a"] * 8 + ["b"] * 3) == 4  # a b a b a b a a a a a: 4 repeats are unavoidable
    assert min_possible_runs([]) == 0


def test_spread_models_is_random_yet_complete() -> None:
    c = cands({"a": 4, "b": 4, "c": 4})
    orders = {tuple(x.stimulus_id for x in spread_models(c, np.random.default_rng(s))) for s in range(20)}
    assert len(orders) > 10
    assert all(sorted(o) == sorted(x.stimulus_id for x in c) for o in orders)


def test_input_not_mutated() -> None:
    c = cands({"a": 3, "b": 3})
    before = list(c)
    build_playlist(trials=c, order=OrderRules(subset_size=2), method=Method(), session_seed=1)
    assert c == before


def test_repetitions_and_practice_first() -> None:
    c = cands({"a": 3, "b": 3})
    practice = [Candidate(99, "p", None, "practice")]
    p = build_playlist(trials=c, practice=practice, order=OrderRules(repetitions=2), method=Method(), session_seed=5)
    assert p[0].phase == "practice" and p[0].stimulus_id == 99
    counts = Counter(t.stimulus_id for t in p if t.phase == "trial")
    assert set(counts.values()) == {2} and len(counts) == 6
    reps = Counter((t.stimulus_id, t.repetition) for t in p if t.phase == "trial")
    assert set(reps.values()) == {1}  # each copy numbered 0 and 1
    assert [t.position for t in p] == list(range(len(p)))


def test_balanced_subsets_spread_votes_evenly() -> None:
    c = cands({"a": 10, "b": 10})
    votes: Counter[int] = Counter()
    for session in range(30):
        p = build_playlist(trials=c, order=OrderRules(subset_size=6), method=Method(), session_seed=session,
                           votes=dict(votes))
        assert sum(1 for t in p if t.phase == "trial") == 6
        votes.update(t.stimulus_id for t in p)
    assert max(votes.values()) - min(votes[x.stimulus_id] for x in c) <= 1  # 180 votes over 20 stimuli: 9 each


def test_balanced_subset_prefers_fewest_votes() -> None:
    c = cands({"a": 4})
    chosen = balanced_subset(c, 2, {1: 5, 2: 0, 3: 5, 4: 0}, np.random.default_rng(0))
    assert {x.stimulus_id for x in chosen} == {2, 4}


def test_always_items_kept_with_subset() -> None:
    c = cands({"a": 5, "b": 5})
    gold = [Candidate(500, "a", 1, "gold")]
    p = build_playlist(trials=c, always=gold, order=OrderRules(subset_size=2), method=Method(), session_seed=0)
    assert 500 in {t.stimulus_id for t in p} and len(p) == 3


def test_counterbalanced_sides_are_half_and_half() -> None:
    sides = reference_sides(11, Method(reference_side="counterbalanced"), np.random.default_rng(1))
    assert Counter(sides) == {"left": 6, "right": 5}
    assert reference_sides(3, Method(reference_side="right"), np.random.default_rng(1)) == ["right"] * 3


def test_no_shuffle_keeps_order() -> None:
    c = cands({"a": 2, "b": 2})
    p = build_playlist(trials=c, order=OrderRules(shuffle=False), method=Method(), session_seed=9)
    assert [t.stimulus_id for t in p] == [x.stimulus_id for x in c]
