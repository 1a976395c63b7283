"""Stimulus files: only paths recorded in the database are served (a request never names a path)."""

from __future__ import annotations

from sqlalchemy import select

from meshstudy.db.engine import Database
from meshstudy.db.models import Stimulus
from meshstudy.services.errors import NotFoundError


def stimulus_file(db: Database, stimulus_id: int) -> tuple[str, str]:
    """(absolute GLB path, sha256) of a stored stimulus; only paths recorded in the database are served."""
    with db.read() as s:
        row = s.execute(select(Stimulus.glb_path, Stimulus.glb_sha256).where(Stimulus.id == stimulus_id)).first()
    if row is None:
        raise NotFoundError(f"no stimulus {stimulus_id}")
    return row[0], row[1]
