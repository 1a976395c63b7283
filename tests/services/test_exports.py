"""Promise 6 of RELIABILITY.md: exports hold exactly the database's rows and stream (memory stays flat)."""

from __future__ import annotations

import csv
import io
import json
import tracemalloc
from pathlib import Path

from sqlalchemy import func, insert, select

from meshstudy.db.engine import Database
from meshstudy.db.migrate import upgrade
from meshstudy.db.models import ParticipantSession, Rating, Trial
from meshstudy.services import results, sessions
from tests.db.factories import make_study


def _fill(db: Database, n_sessions: int, study_id: str = "demo") -> int:
    """Start sessions through the service, then rate every trial with bulk inserts (fast)."""
    ids = [sessions.start_session(db, study_id, external={}, screen=None, user_agent=None).session_id
           for _ in range(n_sessions)]
    with db.write() as s:
        trials = s.execute(select(Trial.id, Trial.session_id).where(Trial.session_id.in_(ids))).all()
        s.execute(insert(Rating), [
            {"client_id": f"bulk-{study_id}-{tid:08d}", "trial_id": tid, "session_id": sid, "score": tid % 11,
             "response_time_ms": 1000, "interaction": {"rotations": 1, "window": {"width": 800, "height": 600}},
             "payload_sha256": "0" * 64} for tid, sid in trials])
    return len(trials)


def _peak_csv(db: Database, study_id: str) -> tuple[int, int, int]:
    """(rows, bytes, peak traced memory) of streaming the CSV export of a study."""
    for _ in results.export_csv(db, study_id):  # warm up: compiled-statement caches, first imports
        pass
    tracemalloc.start()
    rows, size = -1, 0  # the header line is not a row
    for chunk in results.export_csv(db, study_id):
        size += len(chunk)
        rows += chunk.count("\n")
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return rows, size, peak


def test_exports_have_every_row_and_stream(tmp_path: Path) -> None:
    db = Database.from_url(f"sqlite:///{tmp_path / 'x.sqlite'}")
    upgrade(db.engine)
    make_study(db, tmp_path, "small", variants=24)  # 50 trials per session
    make_study(db, tmp_path, "large", variants=24)
    n_small, n_large = _fill(db, 40, "small"), _fill(db, 200, "large")  # 2,000 and 10,000 ratings
    with db.read() as s:
        assert s.scalar(select(func.count()).select_from(Rating)) == n_small + n_large == 12_000
        assert s.scalar(select(func.count()).select_from(ParticipantSession)) == 240

    rows_small, size_small, peak_small = _peak_csv(db, "small")
    rows_large, size_large, peak_large = _peak_csv(db, "large")
    assert (rows_small, rows_large) == (n_small, n_large)  # exactly the database's rows
    assert size_large > 4.5 * size_small
    # five times the rows, about the same memory: the export streams in batches
    assert peak_large < 1.5 * peak_small + 200_000, (peak_small, peak_large)

    as_json = json.loads("".join(results.export_json(db, "large")))
    assert len(as_json) == n_large and {r["model"] for r in as_json} == {"king", "blob"}
    parsed = list(csv.DictReader(io.StringIO("".join(results.export_csv(db, "large")))))
    assert len(parsed) == n_large and len({r["rating_id"] for r in parsed}) == n_large
    db.dispose()
