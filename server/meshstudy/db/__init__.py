"""Database: SQLAlchemy 2 tables, engine and session setup, Alembic migrations."""
