"""API test fixtures: an app on a fresh database (SQLite file, and PostgreSQL when configured)."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from pydantic import SecretStr

from meshstudy.api.app import create_app
from meshstudy.db.engine import Database
from meshstudy.settings import Settings
from tests.api._client import TestClient
from tests.db.factories import db, db_url, make_study, postgres_base_url  # noqa: F401  (fixtures)

RESEARCHER = "researcher-token-for-tests-0123456789"


@pytest.fixture
def settings(tmp_path: Path, db_url: str) -> Settings:  # noqa: F811
    return Settings(database_url=db_url, researcher_token=SecretStr(RESEARCHER), data_dir=tmp_path / "data")


@pytest.fixture
def client(settings: Settings, db: Database) -> Iterator[TestClient]:  # noqa: F811
    with TestClient(create_app(settings, db=db)) as c:
        yield c


@pytest.fixture
def study(db: Database, tmp_path: Path) -> Any:  # noqa: F811
    return make_study(db, tmp_path)


def admin_headers() -> dict[str, str]:
    return {"Authorization": f"Bearer {RESEARCHER}"}


def start(client: TestClient, study_id: str = "demo", **body: Any) -> tuple[str, dict[str, str]]:
    """Start a session; returns (session id, headers with its token)."""
    r = client.post(f"/api/studies/{study_id}/sessions", json={"consent": True, **body})
    assert r.status_code == 201, r.text
    data = r.json()
    return data["session_id"], {"Authorization": f"Bearer {data['token']}"}


def rating_body(score: int = 5, **extra: Any) -> dict[str, Any]:
    return {"rating_id": str(uuid.uuid4()), "score": score, "response_time_ms": 1234,
            "interaction": {"time_on_trial_ms": 4000, "rotations": 3, "rotation_extent_deg": 90.0, "zooms": 1,
                            "camera_samples": [[0, 0, 0, 3, 0, 0, 0, 1]], "window": {"width": 1280, "height": 800}},
            **extra}


def rate(client: TestClient, sid: str, headers: dict[str, str], trial_id: int, body: dict[str, Any]) -> Any:
    return client.put(f"/api/sessions/{sid}/trials/{trial_id}/rating", json=body, headers=headers)
