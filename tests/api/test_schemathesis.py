"""Promise 15 of RELIABILITY.md: schemathesis, driven by the OpenAPI schema, finds no 5xx and no response that
violates the schema. Generated requests go through the app in process (ASGI), with the researcher token so the
admin endpoints are explored too; a few examples per operation keep this fast."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

schemathesis = pytest.importorskip("schemathesis", reason="schemathesis is not installed (pip install schemathesis)")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from pydantic import SecretStr  # noqa: E402
from schemathesis.checks import not_a_server_error  # noqa: E402
from schemathesis.specs.openapi.checks import (  # noqa: E402
    content_type_conformance,
    response_schema_conformance,
)

from meshstudy.api.app import create_app  # noqa: E402
from meshstudy.db.engine import Database  # noqa: E402
from meshstudy.db.migrate import upgrade  # noqa: E402
from meshstudy.settings import Settings  # noqa: E402
from tests.api.conftest import RESEARCHER  # noqa: E402
from tests.db.factories import make_study  # noqa: E402


@pytest.fixture(scope="module")
def api_schema(tmp_path_factory: pytest.TempPathFactory) -> Any:
    tmp: Path = tmp_path_factory.mktemp("schemathesis")
    url = f"sqlite:///{tmp / 'fuzz.sqlite'}"
    db = Database.from_url(url)
    upgrade(db.engine)
    make_study(db, tmp)
    app = create_app(Settings(database_url=url, researcher_token=SecretStr(RESEARCHER), data_dir=tmp), db=db)
    return schemathesis.openapi.from_asgi("/openapi.json", app)


def test_no_server_error_and_responses_match_the_schema(api_schema: Any) -> None:
    operations = [result.ok() for result in api_schema.get_all_operations()]
    assert len(operations) >= 10
    for operation in operations:

        @given(case=operation.as_strategy())
        @settings(max_examples=15, deadline=None, suppress_health_check=list(HealthCheck), database=None)
        def run(case: Any) -> None:
            case.call_and_validate(
                headers={"Authorization": f"Bearer {RESEARCHER}"},
                checks=[not_a_server_error, response_schema_conformance, content_type_conformance],
            )

        run()


def test_ratings_of_a_real_session_never_fail_on_either_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Fuzz bodies for one real session's real trials, through the fast path and then the general path.

    The generic test above mostly meets 404s on participant routes (its ids are random); here every request
    reaches the rating code with a valid token and trial, so both paths see arbitrary scores, ids and
    interaction summaries: no 5xx, responses as documented, and the counters always equal the ratings stored.
    """
    import itertools

    from sqlalchemy import func, select

    from meshstudy.db.models import ParticipantSession, Rating
    from meshstudy.services.ratings_fast import FastRatings
    from tests.api._client import TestClient

    url = f"sqlite:///{tmp_path / 'fuzz-ratings.sqlite'}"
    db = Database.from_url(url)
    upgrade(db.engine)
    make_study(db, tmp_path, variants=12)
    app = create_app(Settings(database_url=url, researcher_token=SecretStr(RESEARCHER), data_dir=tmp_path), db=db)
    with TestClient(app) as client:
        r = client.post("/api/studies/demo/sessions", json={"consent": True})
        sid, token = r.json()["session_id"], r.json()["token"]
        trials = [t["id"] for t in client.get(f"/api/sessions/{sid}",
                                              headers={"Authorization": f"Bearer {token}"}).json()["trials"]]
    operation = schemathesis.openapi.from_asgi("/openapi.json", app)[
        "/api/sessions/{session_id}/trials/{trial_id}/rating"]["PUT"]
    trial_ids = itertools.cycle(trials)  # new ratings, resends and conflicts all come up
    in_scale = itertools.cycle([True, False])
    submit = FastRatings.submit
    stored_fast: list[int] = []

    async def counted(self: FastRatings, *args: Any) -> Any:
        result = await submit(self, *args)
        stored_fast.extend([] if result is None else [1])
        return result

    async def general_only(self: FastRatings, *args: Any) -> None:
        return None

    for path in (counted, general_only):
        monkeypatch.setattr(FastRatings, "submit", path)

        @given(case=operation.as_strategy())
        @settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck), database=None,
                  derandomize=True)
        def run(case: Any) -> None:
            case.path_parameters = {"session_id": sid, "trial_id": next(trial_ids)}
            if isinstance(case.body, dict) and isinstance(case.body.get("score"), int) and next(in_scale):
                case.body["score"] %= 11  # half of the scores on the scale, or nearly none would be stored
            case.call_and_validate(headers={"Authorization": f"Bearer {token}"},
                                   checks=[not_a_server_error, response_schema_conformance])

        run()
    assert stored_fast, "no fuzzed rating was stored by the fast path: the test did not exercise it"
    with db.read() as s:
        stored = s.scalar(select(func.count()).select_from(Rating).where(Rating.session_id == sid))
        assert stored and s.get_one(ParticipantSession, sid).n_rated == stored
    db.dispose()
