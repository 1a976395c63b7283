"""Synthetic studies with known answers: observers whose scores are a known monotone function of a metric.

``simulate_study(db, tmp_path, ...)`` stores a study (tiny GLBs, no generation) whose processed stimuli have an
``ase`` value on a grid, a ``rms`` that is ASE plus noise, and a ``ftar`` that does not follow the scores; then
sessions, trials and ratings straight into the tables (one bulk insert per table). Observer scores are
``round(scale * (1 - exp(-ase / 0.4)) + bias + noise)`` clipped to the scale: a known monotone function of ASE.
One planted observer is 3 points off the truth, above it on mild pairs and below it on strong ones
(outliers on both sides, what BT.500 rejects).
"""

from __future__ import annotations

import hashlib
import uuid
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import insert, select

from meshstudy.db.engine import Database
from meshstudy.db.models import Model, ParticipantSession, Rating, Stimulus, Trial
from meshstudy.geometry.gltf import to_glb
from meshstudy.services.studies import StimulusInput, sync_study
from meshstudy.studies.config import parse_study_config
from tests.db.factories import TETRA_F, TETRA_V

SCALE_MAX = 10


def true_score(ase: np.ndarray) -> np.ndarray:
    """The noiseless score of a stimulus with metric value ``ase`` (monotone increasing)."""
    return SCALE_MAX * (1 - np.exp(-np.asarray(ase, dtype=np.float64) / 0.4))


@dataclass
class SimulatedStudy:
    study_id: str
    stimulus_ids: dict[tuple[str, str], int]
    ase: dict[int, float]
    planted: str | None
    sessions: list[str]
    # every rating inserted: (session id, stimulus id, phase, kind, score)
    ratings: list[tuple[str, int, str, str, int]] = field(default_factory=list)


def simulate_study(
    db: Database, tmp_path: Path, *, study_id: str = "sim", title: str | None = None,
    models: tuple[str, ...] = ("king", "blob"), families: dict[str, int] | None = None, observers: int = 30,
    planted: bool = True, practice: int = 2, gold: int = 1, noise_sd: float = 0.3, bias_sd: float = 0.15,
    seed: int = 3,
    metrics: tuple[str, ...] = ("ase", "rms", "ftar"), extra_metrics: int = 0,
) -> SimulatedStudy:
    """Store a study with ``models`` x (original + ``families[f]`` variants of each family f) and ratings of
    ``observers`` simulated observers (plus one planted inconsistent one when ``planted``). Each observer rates
    each stimulus once in the trial phase (the references as hidden references), ``practice`` practice trials
    (absurd scores, to prove they are left out) and ``gold`` gold trials."""
    rng = np.random.default_rng(seed)
    metric_rng = np.random.default_rng(seed + 1000)  # its own stream: the choice of metrics leaves scores alone
    fams = families if families is not None else {"noise": 4, "watermark": 4}
    variants: list[dict[str, Any]] = []
    for fam, count in fams.items():
        variants += [{"id": f"{fam}-{k + 1}", "distortion": "noise", "params": {"amplitude": 0.001 * (k + 1)},
                      "seed": k} for k in range(count)]
    config = parse_study_config({
        "id": study_id, "title": title or f"Simulated {study_id}",
        "models": [{"id": m, "shape": "chess_king", "variants": variants} for m in models],
    }, "<sim>")
    out = tmp_path / "stimuli" / study_id
    out.mkdir(parents=True, exist_ok=True)
    items: list[StimulusInput] = []
    ase_of: dict[tuple[str, str], float] = {}
    for mi, model in enumerate(models):
        names = ["original", *(v["id"] for v in variants)]
        for vi, variant in enumerate(names):
            glb = to_glb(TETRA_V * (1 + 0.01 * vi) + mi, TETRA_F)
            path = out / f"{model}-{variant}.glb"
            path.write_bytes(glb)
            fam = "reference" if vi == 0 else variant.rsplit("-", 1)[0]
            k = 0 if vi == 0 else int(variant.rsplit("-", 1)[1])
            # ASE grows with k; the watermark family sits higher, so pooling over families still ranks well
            ase = 0.0 if vi == 0 else 0.15 * k * (1.6 if fam == "watermark" else 1.0) * (1 + 0.1 * mi)
            ase_of[(model, variant)] = ase
            every: dict[str, tuple[str, float | None]] = {
                "ase": ("1.0", ase),
                "rms": ("1.0", ase * 0.01 + float(metric_rng.normal(0, 0.002))),  # ASE plus noise
                "ftar": ("1.0", float(metric_rng.uniform(0, 1))),  # unrelated to the scores
            }
            values = {name: every[name] for name in metrics}
            for e in range(extra_metrics):
                values[f"extra{e}"] = ("1.0", ase + float(metric_rng.normal(0, 0.05 * (e + 1))))
            items.append(StimulusInput(
                model=model, variant=variant, is_reference=vi == 0, glb_path=path,
                glb_sha256=hashlib.sha256(glb).hexdigest(), family=fam, distortion=None if vi == 0 else "noise",
                distortion_version=None if vi == 0 else "1", params={} if vi == 0 else {"amplitude": 0.001 * k},
                seed=None if vi == 0 else k, metrics=values, n_vertices=4, n_faces=4,
            ))
    sync_study(db, config, items)
    with db.read() as s:
        ids = {(key, variant): sid for sid, key, variant in s.execute(
            select(Stimulus.id, Model.key, Stimulus.variant).join(Model).where(Model.study_id == study_id))}
    sim = SimulatedStudy(study_id, ids, {ids[k]: v for k, v in ase_of.items()}, None, [])
    stim_keys = sorted(ids)
    ref_of = {m: ids[(m, "original")] for m in models}
    model_of = {v: k[0] for k, v in ids.items()}
    now = datetime.now(UTC)
    session_rows, trial_rows, rating_rows = [], [], []
    trial_id = 1 + _max_trial_id(db)
    n_obs = observers + (1 if planted else 0)
    for o in range(n_obs):
        is_planted = planted and o == n_obs - 1
        sid = uuid.uuid4().hex
        sim.sessions.append(sid)
        if is_planted:
            sim.planted = sid
        bias = float(rng.normal(0, bias_sd))
        playlist: list[tuple[str, str, int]] = []
        for p in range(practice):
            playlist.append(("practice", "normal", ids[stim_keys[p % len(stim_keys)]]))
        for key in stim_keys:
            stim = ids[key]
            playlist.append(("trial", "hidden_reference" if key[1] == "original" else "normal", stim))
        for _g in range(gold):
            playlist.append(("trial", "gold", ids[(models[0], variants[-1]["id"])]))
        session_rows.append({
            "id": sid, "study_id": study_id, "token_sha256": hashlib.sha256(sid.encode()).hexdigest(),
            "external_pid": f"P{o:03d}", "external": {}, "consent_at": now, "seed": o, "status": "complete",
            "n_trials": len(playlist), "n_rated": len(playlist), "questionnaire_done": True,
            "completion_code": f"C{o:05d}", "started_at": now, "last_seen_at": now,
        })
        for pos, (phase, kind, stim) in enumerate(playlist):
            if phase == "practice":
                score = SCALE_MAX  # absurd on purpose: a practice rating that leaked into MOS would show
            else:
                t = float(true_score(np.array(sim.ase[stim])))
                # the planted observer is 3 points off, upwards on mild pairs and downwards on strong ones
                value = (t + 3 if t < SCALE_MAX / 2 else t - 3) if is_planted else t + bias + rng.normal(0, noise_sd)
                score = int(np.clip(np.rint(value), 0, SCALE_MAX))
            ref = None if kind == "hidden_reference" else ref_of[model_of[stim]]
            trial_rows.append({"id": trial_id, "session_id": sid, "position": pos, "phase": phase, "kind": kind,
                               "repetition": 0, "stimulus_id": stim, "reference_id": ref, "reference_side": "left"})
            rating_rows.append({"client_id": uuid.uuid4().hex, "trial_id": trial_id, "session_id": sid,
                                "score": score, "response_time_ms": 2000, "interaction": None,
                                "payload_sha256": "0" * 64, "created_at": now})
            sim.ratings.append((sid, stim, phase, kind, score))
            trial_id += 1
    with db.write() as s:
        s.execute(insert(ParticipantSession), session_rows)
        s.execute(insert(Trial), trial_rows)
        s.execute(insert(Rating), rating_rows)
    return sim


def _max_trial_id(db: Database) -> int:
    from sqlalchemy import func

    with db.read() as s:
        return int(s.scalar(select(func.max(Trial.id))) or 0)
