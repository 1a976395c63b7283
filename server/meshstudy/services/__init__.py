"""Use cases that touch the database: sessions, ratings, progress, results, exports."""
