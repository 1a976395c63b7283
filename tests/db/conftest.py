from tests.db.factories import db, db_url, postgres_base_url  # noqa: F401  (fixtures)
