"""One study's analysis from the database: MOS per stimulus, observer screening, metric correlations.

Only ratings of the ``'trial'`` phase count (practice is never analysed). Gold trials are quality control
(flagged by :func:`meshstudy.services.results.quality_flags`) and are left out of MOS, screening and
correlations; hidden-reference trials give the reference stimulus its MOS and the processed stimuli their DMOS.
Raw ratings are never changed: screening and z-scores act on copies in memory.

Four queries (study, stimuli, metric values, ratings), numpy and :mod:`meshstudy.stats` after that. The
bootstrap is seeded, so the same data and options give the same report; bootstrap results are cached in the
process by their exact inputs, so a dashboard asking again for unchanged data does not pay for them again.
"""

from __future__ import annotations

import hashlib
import re
import threading
import warnings
from collections import OrderedDict
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any, Literal, Protocol, TypeVar

import numpy as np
from sqlalchemy import select

from meshstudy.db.engine import Database
from meshstudy.db.models import MetricValue, Model, ParticipantSession, Rating, Stimulus, Study, Trial
from meshstudy.errors import MeshstudyError
from meshstudy.services._time import now
from meshstudy.services.errors import InvalidInputError, NotFoundError
from meshstudy.services.studies import parsed_config
from meshstudy.stats import (
    CorrelationResult,
    benchmark_metric,
    bt500_screening,
    compare_dependent_correlations,
    dmos,
    mean_opinion_scores,
    zscore_by_observer,
)

Screening = Literal["bt500", "none"]
SCREENINGS: tuple[str, ...] = ("bt500", "none")
ASE = "ase"
MIN_GROUP = 4  # a logistic mapping has 4 parameters: fewer stimuli than that cannot be benchmarked
MIN_WILLIAMS = 5  # Williams' t has n - 3 degrees of freedom


class NoRatingsError(MeshstudyError):
    """A study that has no trial-phase rating yet: there is nothing to analyse."""


@dataclass(frozen=True)
class AnalysisOptions:
    """Report options: BT.500 screening or none, per-observer z-scores, the seeded bootstrap's size."""

    screening: Screening = "bt500"
    zscore: bool = False
    n_resamples: int = 2000
    seed: int = 0

    def __post_init__(self) -> None:
        if self.screening not in SCREENINGS:
            raise InvalidInputError(f"unknown screening {self.screening!r}: use one of {', '.join(SCREENINGS)}")
        if self.n_resamples < 100:
            raise InvalidInputError(f"the bootstrap needs at least 100 resamples, got {self.n_resamples}")


@dataclass(frozen=True)
class StimulusResult:
    """One stimulus: what it is, its ratings' MOS / SD / 95 % Student-t CI (``None`` without ratings), DMOS
    against the model's hidden reference (``None`` without one), and every stored metric (``metrics`` name ->
    value of the version in ``metric_versions``)."""

    stimulus_id: int
    model: str
    variant: str
    label: str
    family: str | None
    distortion: str | None
    distortion_version: str | None
    params: dict[str, Any]
    is_reference: bool
    n: int
    mos: float | None
    sd: float | None
    ci_low: float | None
    ci_high: float | None
    dmos: float | None
    dmos_n: int
    metrics: dict[str, float | None]
    metric_versions: dict[str, str]


@dataclass(frozen=True)
class ScreeningRow:
    """One observer (session) under BT.500: ``n`` stimuli rated, P / Q counts, the decision and its reason."""

    session_id: str
    external_pid: str | None
    n: int
    p: int
    q: int
    rejected: bool
    reason: str


@dataclass(frozen=True)
class CorrelationRow:
    """One metric against MOS over one group of processed stimuli (``None`` = pooled over models / families)."""

    metric: str
    version: str
    model: str | None
    family: str | None
    result: CorrelationResult


@dataclass(frozen=True)
class ComparisonRow:
    """Williams' t of ``r(MOS, metric_a) = r(MOS, metric_b)`` on one group, after each metric's logistic mapping."""

    metric_a: str
    metric_b: str
    model: str | None
    family: str | None
    n: int
    r_a: float
    r_b: float
    t: float
    p_value: float


@dataclass(frozen=True)
class StudyAnalysis:
    """Everything a report shows. ``os_stimulus`` / ``os_score`` (N,) are the individual opinion scores used
    (after screening; z-scores when ``options.zscore``), for the OS figures; ``raw_observer`` /
    ``raw_stimulus`` / ``raw_score`` (M,) every trial-phase rating (gold pairs aside) before screening."""

    study_id: str
    title: str
    generated_at: datetime
    options: AnalysisOptions
    scale: tuple[int, int]
    counts: dict[str, int]
    stimuli: list[StimulusResult]
    screening: list[ScreeningRow]
    correlations: list[CorrelationRow]
    comparisons: list[ComparisonRow]
    metrics: list[tuple[str, str]]
    notes: list[str]
    os_stimulus: np.ndarray = field(repr=False)
    os_score: np.ndarray = field(repr=False)
    raw_observer: np.ndarray = field(repr=False)
    raw_stimulus: np.ndarray = field(repr=False)
    raw_score: np.ndarray = field(repr=False)

    def group_label(self, model: str | None, family: str | None) -> str:
        return f"{model or 'all models'} / {family or 'all families'}"


def _version_key(version: str) -> tuple[Any, ...]:
    """'1.10' after '1.9': numeric parts compare as numbers."""
    return tuple((0, int(p)) if p.isdigit() else (1, p) for p in re.split(r"[.\-_]", version))


# -- the bootstrap cache: same inputs, same seed -> same result, so a repeat request costs nothing ---------------
_CACHE_SIZE = 2048
_cache: OrderedDict[bytes, CorrelationResult] = OrderedDict()
_cache_lock = threading.Lock()


def _benchmark(x: np.ndarray, y: np.ndarray, options: AnalysisOptions) -> CorrelationResult:
    key = hashlib.sha256(
        x.tobytes() + b"|" + y.tobytes() + f"|{options.n_resamples}|{options.seed}".encode()
    ).digest()
    with _cache_lock:
        hit = _cache.get(key)
        if hit is not None:
            _cache.move_to_end(key)
            return hit
    result = benchmark_metric(x, y, n_resamples=options.n_resamples, seed=options.seed)
    with _cache_lock:
        _cache[key] = result
        while len(_cache) > _CACHE_SIZE:
            _cache.popitem(last=False)
    return result


def _finite_or_none(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def analyse(
    db: Database,
    study_id: str,
    options: AnalysisOptions | None = None,
    *,
    require_ratings: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> StudyAnalysis:
    """The analysis of study ``study_id`` with ``options`` (default: BT.500 screening, raw scores).

    Raises :class:`NotFoundError` for an unknown study, and :class:`NoRatingsError` when no trial rating is
    stored yet, unless ``require_ratings`` is false (then an empty analysis comes back: counts 0, empty lists).
    ``progress(done, total)`` is called after each correlation group x metric.
    """
    opts = options or AnalysisOptions()
    with db.read() as s:
        study = s.get(Study, study_id)
        if study is None:
            raise NotFoundError(f"no study {study_id!r}: see 'GET /api/admin/studies' or the configs loaded")
        cfg = parsed_config(study)
        title = study.title
        stim_rows = s.execute(
            select(Stimulus.id, Model.key, Stimulus.variant, Stimulus.label, Stimulus.family, Stimulus.distortion,
                   Stimulus.distortion_version, Stimulus.params, Stimulus.is_reference)
            .join(Model, Stimulus.model_id == Model.id).where(Model.study_id == study_id).order_by(Stimulus.id)
        ).all()
        metric_rows = s.execute(
            select(MetricValue.stimulus_id, MetricValue.name, MetricValue.version, MetricValue.value)
            .join(Stimulus, MetricValue.stimulus_id == Stimulus.id).join(Model, Stimulus.model_id == Model.id)
            .where(Model.study_id == study_id)
        ).all()
        rating_rows = s.execute(
            select(Rating.session_id, ParticipantSession.external_pid, Trial.phase, Trial.kind, Trial.stimulus_id,
                   Rating.score)
            .join(Trial, Rating.trial_id == Trial.id)
            .join(ParticipantSession, Rating.session_id == ParticipantSession.id)
            .where(ParticipantSession.study_id == study_id).order_by(Rating.id)
        ).all()

    notes: list[str] = []
    scale = (cfg.scale.min, cfg.scale.max)
    phase = np.array([r[2] for r in rating_rows], dtype=object)
    kind = np.array([r[3] for r in rating_rows], dtype=object)
    used = (phase == "trial") & (kind != "gold")
    n_practice = int((phase != "trial").sum())
    n_gold = int(((phase == "trial") & (kind == "gold")).sum())
    if n_practice:
        notes.append(f"{n_practice} practice ratings left out (practice is never analysed)")
    if n_gold:
        notes.append(f"{n_gold} gold-pair ratings left out (quality control only; see the session quality flags)")

    if not used.any():
        if require_ratings:
            raise NoRatingsError(
                f"study {study_id!r} has no trial ratings yet ({len(rating_rows)} ratings stored, practice and "
                "gold pairs are not analysed): wait for participants, or check the study id"
            )
        return StudyAnalysis(
            study_id, title, now(), opts, scale, {"observers": 0, "observers_rejected": 0, "ratings_used": 0},
            [], [], [], [], [], [*notes, "no trial ratings yet"], np.zeros(0, dtype=np.int64), np.zeros(0),
            np.zeros(0, dtype=object), np.zeros(0, dtype=np.int64), np.zeros(0),
        )

    observer = np.array([r[0] for r in rating_rows], dtype=object)[used]
    stim_of = np.array([r[4] for r in rating_rows], dtype=np.int64)[used]
    score = np.array([r[5] for r in rating_rows], dtype=np.float64)[used]
    pid_of: dict[Hashable, str | None] = {r[0]: r[1] for r in rating_rows}
    n_observers = len(dict.fromkeys(observer))
    raw = (observer.copy(), stim_of.copy(), score.copy())

    # -- screening (on the raw scores), then optional z-scores of the kept observers' ratings -------------------
    screening: list[ScreeningRow] = []
    rejected: set[Hashable] = set()
    if opts.screening == "bt500":
        for row in bt500_screening(list(observer), list(stim_of), score):
            screening.append(ScreeningRow(str(row.observer), pid_of.get(row.observer), row.n, row.p, row.q,
                                          row.rejected, row.reason))
            if row.rejected:
                rejected.add(row.observer)
        if rejected:
            notes.append(f"{len(rejected)} observers rejected by BT.500 screening; their ratings are left out")
    else:
        notes.append("observer screening off (screening=none): every observer's ratings are used")
    keep = np.array([o not in rejected for o in observer], dtype=bool)
    observer, stim_of, score = observer[keep], stim_of[keep], score[keep]
    if opts.zscore and len(score):
        score = zscore_by_observer(list(observer), score)
        notes.append("scores z-normalised per observer (MOS, SD, CI and DMOS are in observer standard deviations)")

    # -- MOS, DMOS --------------------------------------------------------------------------------------------
    mos_by = {row.stimulus: row for row in mean_opinion_scores(list(stim_of), score)}
    ref_of_model = {key: sid for sid, key, _v, _l, _f, _d, _dv, _p, is_ref in stim_rows if is_ref}
    reference_of: dict[Hashable, Hashable] = {
        sid: ref_of_model[key] for sid, key, *_rest, is_ref in stim_rows if not is_ref and key in ref_of_model
    }
    dmos_by = {row.stimulus: row for row in dmos(list(observer), list(stim_of), score, reference_of)}

    # -- metrics: per name, the highest version stored in the study ------------------------------------------
    versions: dict[str, set[str]] = {}
    for _sid, name, version, _value in metric_rows:
        versions.setdefault(name, set()).add(version)
    chosen = {name: max(vs, key=_version_key) for name, vs in versions.items()}
    for name, vs in sorted(versions.items()):
        if len(vs) > 1:
            notes.append(f"metric {name}: versions {', '.join(sorted(vs, key=_version_key))} stored; "
                         f"version {chosen[name]} is used (older values are ignored)")
    metric_names = sorted(chosen)
    values: dict[int, dict[str, float | None]] = {}
    for sid, name, version, value in metric_rows:
        if chosen[name] == version:
            values.setdefault(sid, {})[name] = None if value is None or not np.isfinite(value) else float(value)

    stimuli: list[StimulusResult] = []
    for sid, key, variant, label, family, distortion, dversion, params, is_ref in stim_rows:
        m = mos_by.get(sid)
        d = dmos_by.get(sid)
        stimuli.append(StimulusResult(
            stimulus_id=sid, model=key, variant=variant, label=label or "", family=family, distortion=distortion,
            distortion_version=dversion, params=dict(params or {}), is_reference=bool(is_ref),
            n=0 if m is None else m.n, mos=None if m is None else _finite_or_none(m.mos),
            sd=None if m is None else _finite_or_none(m.sd), ci_low=None if m is None else _finite_or_none(m.ci_low),
            ci_high=None if m is None else _finite_or_none(m.ci_high),
            dmos=None if d is None else _finite_or_none(d.mos), dmos_n=0 if d is None else d.n,
            metrics={name: values.get(sid, {}).get(name) for name in metric_names},
            metric_versions={name: chosen[name] for name in metric_names if name in values.get(sid, {})},
        ))

    correlations, comparisons = correlate(stimuli, metric_names, chosen, opts, notes, progress)
    counts = {"observers": n_observers, "observers_rejected": len(rejected), "ratings_used": len(score)}
    return StudyAnalysis(
        study_id, title, now(), opts, scale, counts, stimuli, screening, correlations, comparisons,
        [(name, chosen[name]) for name in metric_names], notes, stim_of, score, *raw,
    )


class Benchmarkable(Protocol):
    """What the correlation tables need of a stimulus: a study's :class:`StimulusResult`, or a stimulus of an
    existing subjective database (:class:`meshstudy.studies.subjective.RatedStimulus`, ``meshstudy benchmark``)."""

    @property
    def model(self) -> str: ...
    @property
    def family(self) -> str | None: ...
    @property
    def is_reference(self) -> bool: ...
    @property
    def mos(self) -> float | None: ...
    @property
    def metrics(self) -> dict[str, float | None]: ...


B = TypeVar("B", bound=Benchmarkable)


def correlation_groups(stimuli: Sequence[B]) -> list[tuple[str | None, str | None, list[B]]]:
    """The groups of rated processed stimuli (references left out): per model x family, per model pooled over
    its families (the paper's Tables 1 and 2), and pooled over models; in that order."""
    rated = [st for st in stimuli if not st.is_reference and st.mos is not None]
    models = list(dict.fromkeys(st.model for st in rated))
    groups: list[tuple[str | None, str | None, list[B]]] = []
    for model in models:
        mine = [st for st in rated if st.model == model]
        for family in dict.fromkeys(st.family for st in mine):
            groups.append((model, family, [st for st in mine if st.family == family]))
        groups.append((model, None, mine))
    groups.append((None, None, rated))
    return groups


def correlate(
    stimuli: Sequence[Benchmarkable], metric_names: list[str], chosen: dict[str, str], opts: AnalysisOptions,
    notes: list[str], progress: Callable[[int, int], None] | None,
) -> tuple[list[CorrelationRow], list[ComparisonRow]]:
    """Every metric of ``metric_names`` (``chosen``: name -> version) against MOS in each of
    :func:`correlation_groups`, and Williams' test of ASE against each other metric; what could not be computed
    is explained in ``notes`` (appended to). ``progress(done, total)`` after each metric x group."""
    groups = correlation_groups(stimuli)
    if not metric_names:
        notes.append("no metric values stored for this study: no correlations")
        return [], []
    if ASE not in metric_names:
        notes.append(f"no {ASE!r} metric stored: no Williams' tests of ASE against the other metrics")
    total = sum(len(metric_names) for _m, _f, members in groups if len(members) >= MIN_GROUP)
    done = 0
    correlations: list[CorrelationRow] = []
    comparisons: list[ComparisonRow] = []
    for model, family, members in groups:
        where = f"{model or 'all models'} / {family or 'all families'}"
        if len(members) < MIN_GROUP:
            notes.append(f"{where}: {len(members)} rated stimuli, fewer than {MIN_GROUP}: no correlations")
            continue
        y = np.array([st.mos for st in members], dtype=np.float64)
        x_of = {name: np.array([np.nan if st.metrics[name] is None else st.metrics[name] for st in members],
                               dtype=np.float64) for name in metric_names}
        results: dict[str, CorrelationResult] = {}
        for name in metric_names:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # a constant metric or MOS gives NaN, reported as null
                    results[name] = _benchmark(x_of[name], y, opts)
            except ValueError as exc:
                notes.append(f"{where}: {name} not benchmarked ({exc})")
            else:
                correlations.append(CorrelationRow(name, chosen[name], model, family, results[name]))
            done += 1
            if progress is not None:
                progress(done, total)
        if ASE in results:
            for name in metric_names:
                if name == ASE or name not in results:
                    continue
                both = np.isfinite(x_of[ASE]) & np.isfinite(x_of[name])
                if both.sum() < MIN_WILLIAMS:
                    notes.append(f"{where}: {int(both.sum())} stimuli with both {ASE} and {name}, fewer than "
                                 f"{MIN_WILLIAMS}: no Williams' test")
                    continue
                a = results[ASE].mapping(x_of[ASE][both])
                b = results[name].mapping(x_of[name][both])
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # a constant column gives NaN, reported as null
                    test = compare_dependent_correlations(y[both], a, b)
                comparisons.append(ComparisonRow(ASE, name, model, family, test.n, test.r_a, test.r_b, test.t,
                                                 test.p_value))
    return correlations, comparisons
