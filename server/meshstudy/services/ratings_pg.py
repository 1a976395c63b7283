"""Storing a new rating on PostgreSQL in one statement: the common case of the rating hot path.

:meth:`PostgresRatings.submit` either stores a new rating and returns its result, or returns ``None``, and the
caller then runs the general path (:func:`meshstudy.services.ratings.submit_rating`), which decides every other
case exactly as on SQLite: resends, 409s, 404s, races, a changed config, a lost connection. So this path only
ever answers "stored", and it is right whenever it does:

- the token is checked in the statement (its hash against the session's), as is the trial's session and the
  study config whose scale the score was checked against;
- insert, session counters and completion are one autocommit statement: committed before the reply;
- ``ON CONFLICT DO NOTHING`` (both unique keys, rating id and trial) turns a resend or a racing copy into
  "nothing stored here", which the general path then classifies.

Why a second path at all: on PostgreSQL the general path costs about 1.8 ms of CPU and 14 round trips per
rating through SQLAlchemy and the thread pool; this one 0.3 ms and one round trip, on the event loop
(benchmarks/bench_load.py; docs/dev-notes/issue-4-server.md).
"""

from __future__ import annotations

import hmac
from typing import TYPE_CHECKING, Any

from meshstudy.services._time import now
from meshstudy.services.ratings import RatingInput, RatingResult, payload_sha256
from meshstudy.services.sessions import AuthSession, hash_token
from meshstudy.services.studies import cached_config

if TYPE_CHECKING:
    from meshstudy.db.pg_async import AsyncPool

# Table and column names are those of db/models.py (and its migration); tests/api run this path on PostgreSQL.
# The session row is updated only when the insert happened, so "a row came back" means "stored".
_STORE = """
WITH ins AS (
    INSERT INTO rating (client_id, trial_id, session_id, score, response_time_ms, interaction, payload_sha256,
                        created_at)
    SELECT %(client_id)s, t.id, t.session_id, %(score)s, %(response_time_ms)s, %(interaction)s,
           %(payload_sha256)s, %(now)s
    FROM trial t JOIN session s ON s.id = t.session_id JOIN study st ON st.id = s.study_id
    WHERE t.id = %(trial_id)s AND s.id = %(session_id)s AND s.token_sha256 = %(token_sha256)s
      AND st.config_sha256 = %(config_sha256)s
    ON CONFLICT DO NOTHING
    RETURNING session_id
)
UPDATE session SET
    n_rated = n_rated + 1,
    last_seen_at = %(now)s,
    status = CASE WHEN n_rated + 1 >= n_trials AND questionnaire_done THEN 'complete' ELSE status END,
    finished_at = CASE WHEN n_rated + 1 >= n_trials AND questionnaire_done AND status <> 'complete'
                       THEN %(now)s ELSE finished_at END
WHERE id IN (SELECT session_id FROM ins)
RETURNING n_rated
"""

_AUTH = "SELECT s.token_sha256, s.study_id, st.config_sha256 FROM session s JOIN study st ON st.id = s.study_id " \
    "WHERE s.id = %s"


class PostgresRatings:
    """The one-statement rating path, with what it needs to know of sessions it has seen authenticated.

    A session's first rating here looks the session up (one more round trip) and remembers its study and
    config hash for the next ones; sessions the general path authenticated are remembered too. The memory
    holds no secret and is only a hint: the statement checks all of it again, and a stale entry is dropped.
    """

    MAX_SESSIONS = 100_000

    def __init__(self, pool: AsyncPool) -> None:
        self.pool = pool
        self._sessions: dict[str, tuple[str, str]] = {}

    def remember(self, auth: AuthSession) -> None:
        if auth.id not in self._sessions and len(self._sessions) >= self.MAX_SESSIONS:
            del self._sessions[next(iter(self._sessions))]  # the oldest (dicts keep insertion order)
        self._sessions[auth.id] = (auth.study_id, auth.config_sha256)

    async def submit(self, session_id: str, token: str | None, trial_id: int,
                     rating: RatingInput) -> RatingResult | None:
        """The stored rating, or ``None``: then the general path must decide (see the module docstring)."""
        import psycopg

        if not token:
            return None
        token_sha256 = hash_token(token)
        known = self._sessions.get(session_id)
        try:
            if known is None:
                known = await self._authenticate(session_id, token_sha256)
                if known is None:
                    return None  # the general path answers 404
            config = cached_config(known[1])
            if config is None or not config.scale.contains(rating.score):
                return None  # the general path authenticates first, then answers 422
            stored = await self._store(session_id, token_sha256, known[1], trial_id, rating)
        except psycopg.Error:
            return None  # e.g. a connection the server closed: the general path (with its pre-ping) retries
        if stored is None:  # a resend, a conflict, a stale memory...: forget the session until it is seen again
            self._sessions.pop(session_id, None)
        return stored

    async def _authenticate(self, session_id: str, token_sha256: str) -> tuple[str, str] | None:
        """(study id, config hash) of the session if the token is its token; remembered for its next ratings."""
        async with self.pool.connection() as conn:
            cur = await conn.execute(_AUTH, (session_id,))
            row = await cur.fetchone()
        if row is None or not hmac.compare_digest(row[0], token_sha256):
            return None
        self.remember(AuthSession(session_id, row[1], row[2]))
        return row[1], row[2]

    async def _store(self, session_id: str, token_sha256: str, config_sha256: str, trial_id: int,
                     rating: RatingInput) -> RatingResult | None:
        from psycopg.types.json import Json

        t = now()
        params: dict[str, Any] = {
            "client_id": rating.rating_id, "trial_id": trial_id, "session_id": session_id, "score": rating.score,
            "response_time_ms": rating.response_time_ms,
            "interaction": Json(rating.interaction),  # None is stored as JSON null, as SQLAlchemy's JSON does
            "payload_sha256": payload_sha256(trial_id, rating), "now": t,
            "token_sha256": token_sha256, "config_sha256": config_sha256,
        }
        async with self.pool.connection() as conn:
            cur = await conn.execute(_STORE, params)
            row = await cur.fetchone()
        if row is None:
            return None
        return RatingResult(True, rating.rating_id, trial_id, rating.score)

    async def close(self) -> None:
        await self.pool.close()
