"""``meshstudy db upgrade [--db URL]``: bring a database's schema up to date (Alembic migrations)."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("db", help="database maintenance (schema migrations)",
                              description="Database maintenance.")
    sub = p.add_subparsers(dest="db_command", metavar="ACTION", required=True, parser_class=type(p))
    up = sub.add_parser("upgrade", help="apply the schema migrations (safe to run again)",
                        description="Apply every schema migration the database does not have yet.")
    up.add_argument("--db", metavar="URL", help="database URL (default: $MESHSTUDY_DATABASE_URL or the local SQLite)")
    up.set_defaults(func=run_upgrade)


def run_upgrade(args: argparse.Namespace) -> int:
    from sqlalchemy.engine import make_url

    from meshstudy.db.engine import make_engine
    from meshstudy.db.migrate import current_revision, upgrade
    from meshstudy.settings import Settings

    settings = Settings(**({"database_url": args.db} if args.db else {}))
    engine = make_engine(settings.database_url)
    try:
        before = current_revision(engine)
        upgrade(engine)
        after = current_revision(engine)
    finally:
        engine.dispose()
    shown = make_url(settings.database_url).render_as_string(hide_password=True)
    change = "already up to date" if before == after else f"upgraded from {before or 'empty'}"
    print(f"meshstudy db: {shown} at revision {after} ({change})")
    return 0
