"""Promise 1 of RELIABILITY.md: a rating acknowledged with 2xx survives ``kill -9`` of the server.

A real uvicorn process on a SQLite file takes ratings from a client thread; while ratings are still arriving
the process is killed with SIGKILL, restarted on the same file, and every rating that had been acknowledged
must be there; the database must pass ``PRAGMA integrity_check``.
"""

from __future__ import annotations

import sqlite3
import threading
from pathlib import Path
from typing import Any

import httpx
import pytest

from meshstudy.db.engine import Database
from meshstudy.db.migrate import upgrade
from tests.api.conftest import rating_body
from tests.api.live import LiveServer, admin_headers
from tests.db.factories import make_study

pytestmark = pytest.mark.slow


def test_acknowledged_ratings_survive_kill_9(tmp_path: Path) -> None:
    path = tmp_path / "durable.sqlite"
    url = f"sqlite:///{path}"
    db = Database.from_url(url)
    upgrade(db.engine)
    make_study(db, tmp_path, variants=10)  # 22 trials per session
    db.dispose()
    acked: list[str] = []
    stop = threading.Event()
    enough = threading.Event()
    srv = LiveServer(url, tmp_path)
    srv.start()
    try:
        def rate_forever() -> None:
            with httpx.Client(base_url=srv.base, timeout=5) as c:
                while not stop.is_set():
                    r = c.post("/api/studies/demo/sessions", json={"consent": True})
                    sid, h = r.json()["session_id"], {"Authorization": f"Bearer {r.json()['token']}"}
                    trials: list[dict[str, Any]] = c.get(f"/api/sessions/{sid}", headers=h).json()["trials"]
                    for t in trials:
                        body = rating_body(len(acked) % 11)
                        try:
                            resp = c.put(f"/api/sessions/{sid}/trials/{t['id']}/rating", json=body, headers=h)
                        except httpx.HTTPError:
                            return  # the server is gone: this rating was never acknowledged
                        if resp.status_code in (200, 201):
                            acked.append(body["rating_id"])
                        if len(acked) >= 80:
                            enough.set()

        sender = threading.Thread(target=rate_forever, daemon=True)
        sender.start()
        assert enough.wait(60), f"only {len(acked)} ratings acknowledged in 60 s"
        srv.kill9()  # while the sender is still sending
        stop.set()
        sender.join(10)
    finally:
        srv.stop()
    conn = sqlite3.connect(path)
    try:
        assert conn.execute("PRAGMA integrity_check").fetchone() == ("ok",)
    finally:
        conn.close()
    with LiveServer(url, tmp_path) as again, httpx.Client(base_url=again.base, timeout=30) as c:
        stored = {row["rating_id"] for row in c.get("/api/admin/studies/demo/ratings", headers=admin_headers()).json()}
    missing = set(acked) - stored
    assert not missing, f"{len(missing)} of {len(acked)} acknowledged ratings lost"
    assert len(acked) >= 80
