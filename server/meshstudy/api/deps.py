"""Dependencies: the database, participant authentication (load-or-404) and the researcher token."""

from __future__ import annotations

import hmac
from collections.abc import Callable
from typing import Annotated, Any, TypeVar

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.concurrency import run_in_threadpool

from meshstudy.db.engine import Database
from meshstudy.services.errors import UnauthorizedError
from meshstudy.services.ratings_fast import FastRatings
from meshstudy.services.sessions import AuthSession, authenticate
from meshstudy.settings import Settings

T = TypeVar("T")
_bearer = HTTPBearer(auto_error=False)
Credentials = Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]


async def get_db(request: Request) -> Database:
    db: Database = request.app.state.db
    return db


async def get_settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


async def get_fast_ratings(request: Request) -> FastRatings | None:
    """The rating hot path's common case (services/ratings_fast.py); ``None`` before the app has started."""
    fast: FastRatings | None = request.app.state.fast_ratings
    return fast


DbDep = Annotated[Database, Depends(get_db)]
SettingsDep = Annotated[Settings, Depends(get_settings)]
FastRatingsDep = Annotated[FastRatings | None, Depends(get_fast_ratings)]


async def run_db(db: Database, func: Callable[..., T], *args: Any) -> T:
    """Run a short database call of the rating hot path: inline on SQLite, in the thread pool on PostgreSQL.

    SQLite takes one writer at a time, so threads add only hand-offs and GIL contention: inline, the rating
    endpoint did about twice the throughput with a shorter tail (benchmarks/bench_load.py, 420 vs 900/s).
    PostgreSQL commits wait on the server (its WAL flush), and those waits overlap only in threads.
    """
    if db.is_sqlite:
        return func(*args)
    return await run_in_threadpool(func, *args)


async def participant(session_id: str, db: DbDep, credentials: Credentials) -> AuthSession:
    """The session named in the path, if the Bearer token is its token; 404 otherwise (see :func:`run_db`)."""
    return await run_db(db, authenticate, db, session_id, None if credentials is None else credentials.credentials)


async def researcher(settings: SettingsDep, credentials: Credentials) -> None:
    """Pass only with the researcher's Bearer token; 401 otherwise."""
    expected = settings.researcher_token.get_secret_value() if settings.researcher_token is not None else ""
    given = "" if credentials is None else credentials.credentials
    if not expected or not hmac.compare_digest(given.encode(), expected.encode()):
        raise UnauthorizedError("the researcher API needs 'Authorization: Bearer <researcher token>'")


ParticipantDep = Annotated[AuthSession, Depends(participant)]
ResearcherDep = Annotated[None, Depends(researcher)]
