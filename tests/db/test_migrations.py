"""Migrations: upgrade from empty works, is idempotent, and the models match the migrations exactly."""

from __future__ import annotations

import sqlite3
from pathlib import Path

from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect

from meshstudy.db.engine import Database, make_engine
from meshstudy.db.migrate import current_revision, head_revision, is_up_to_date, upgrade
from meshstudy.db.models import Base


def test_upgrade_from_empty_then_models_match(db_url: str) -> None:
    engine = make_engine(db_url)
    try:
        assert current_revision(engine) is None
        upgrade(engine)
        assert current_revision(engine) == head_revision() and is_up_to_date(engine)
        upgrade(engine)  # again: nothing to do, no error
        with engine.connect() as conn:
            diff = compare_metadata(MigrationContext.configure(conn, opts={"compare_type": True}), Base.metadata)
        assert diff == [], f"models and migrations differ: {diff} (write a migration)"
        tables = set(inspect(engine).get_table_names())
        assert {"study", "model", "stimulus", "metric_value", "session", "trial", "rating",
                "questionnaire_answer", "alembic_version"} <= tables
    finally:
        engine.dispose()


def test_constraint_names_follow_the_convention(db: Database) -> None:
    insp = inspect(db.engine)
    uniques = {u["name"] for u in insp.get_unique_constraints("rating")}
    assert uniques == {"uq_rating_client_id", "uq_rating_trial_id"}
    fks = {f["name"] for f in insp.get_foreign_keys("rating")}
    assert "fk_rating_trial_id_trial" in fks


def test_sqlite_pragmas_on_every_connection(tmp_path: Path) -> None:
    db = Database.from_url(f"sqlite:///{tmp_path / 'sub' / 'x.sqlite'}", busy_timeout_ms=1234)
    try:
        with db.engine.connect() as conn:
            assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
            assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
            assert conn.exec_driver_sql("PRAGMA busy_timeout").scalar() == 1234
            assert conn.exec_driver_sql("PRAGMA synchronous").scalar() == 1  # NORMAL (the default)
    finally:
        db.dispose()
    assert (tmp_path / "sub" / "x.sqlite").is_file()  # the folder was made


def _can_write(path: Path) -> bool:
    """Can another connection take the write lock right now (no waiting)?"""
    conn = sqlite3.connect(path, timeout=0, isolation_level=None)
    try:
        conn.execute("BEGIN IMMEDIATE")
        conn.execute("ROLLBACK")
        return True
    except sqlite3.OperationalError as exc:
        assert "locked" in str(exc)
        return False
    finally:
        conn.close()


def test_write_transactions_are_immediate_on_sqlite(tmp_path: Path) -> None:
    path = tmp_path / "x.sqlite"
    db = Database.from_url(f"sqlite:///{path}")
    study = Base.metadata.tables["study"]
    try:
        upgrade(db.engine)
        with db.read() as s:  # a read transaction takes no write lock
            s.execute(study.select())
            assert _can_write(path)
        with db.write() as s:  # a write transaction holds it from its first statement, even a read
            s.execute(study.select())
            assert not _can_write(path)
        assert _can_write(path)
    finally:
        db.dispose()


def test_background_checkpoint_moves_the_wal_into_the_database(tmp_path: Path) -> None:
    import time

    from sqlalchemy import text

    path = tmp_path / "c.sqlite"
    db = Database.from_url(f"sqlite:///{path}", background_checkpoint=True)
    try:
        with db.engine.connect() as conn:
            assert conn.exec_driver_sql("PRAGMA wal_autocheckpoint").scalar() == 0  # not inside requests
        with db.write_conn() as conn:
            conn.execute(text("CREATE TABLE blob (x BLOB)"))
            conn.execute(text("INSERT INTO blob VALUES (zeroblob(2000000))"))
        small = path.stat().st_size
        deadline = time.monotonic() + 10
        while path.stat().st_size < 2_000_000 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert small < 2_000_000 <= path.stat().st_size  # the checkpointer copied the pages in
    finally:
        db.dispose()
