"""Simulated studies analysed once per test run (the bootstrap is the slow part), on SQLite."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import pytest

from meshstudy.db.engine import Database
from meshstudy.db.migrate import upgrade
from meshstudy.services.analysis import AnalysisOptions, StudyAnalysis, analyse
from tests.db.factories import db, db_url, postgres_base_url  # noqa: F401  (fixtures)
from tests.reports.simulate import SimulatedStudy, simulate_study

FAST = AnalysisOptions(n_resamples=200)
FAMILIES = {"noise": 5, "watermark": 5}
TWO_MODELS: dict[str, Any] = {"models": ("king", "blob"), "families": FAMILIES, "metrics": ("ase", "ftar")}
HOSTILE_TITLE = '<script>alert("x")</script> & <img src=x onerror=alert(1)>'


@dataclass
class Analysed:
    db: Database
    url: str
    sim: SimulatedStudy
    analysis: StudyAnalysis


@pytest.fixture(scope="session")
def two_models(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Analysed]:
    """Two models x (original + 5 noise + 5 watermark), ase and ftar, 30 observers + 1 planted, a hostile title."""
    tmp = tmp_path_factory.mktemp("two_models")
    url = f"sqlite:///{tmp / 'two.sqlite'}"
    database = Database.from_url(url)
    upgrade(database.engine)
    sim = simulate_study(database, tmp, title=HOSTILE_TITLE, **TWO_MODELS)
    yield Analysed(database, url, sim, analyse(database, "sim", FAST))
    database.dispose()
