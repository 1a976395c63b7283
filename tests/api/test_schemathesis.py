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
