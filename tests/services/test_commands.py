"""The server's commands: ``meshstudy db upgrade`` and ``meshstudy db load`` (real generation of a tiny study)."""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy import func, select

from meshstudy.cli import main
from meshstudy.db.engine import Database
from meshstudy.db.migrate import current_revision, head_revision
from meshstudy.db.models import MetricValue, Stimulus, Study

CONFIG = """\
id: small
title: Small
models:
  - id: b
    shape: bracket
    variants:
      - {id: noise-1, distortion: noise, params: {amplitude: 0.001}, seed: 1}
phases:
  training:
    - {model: b, variant: original, stated_score: 0}
"""


def test_db_upgrade_twice(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    url = f"sqlite:///{tmp_path / 'x.sqlite'}"
    assert main(["db", "upgrade", "--db", url]) == 0
    assert "upgraded from empty" in capsys.readouterr().out
    assert main(["db", "upgrade", "--db", url]) == 0
    assert "already up to date" in capsys.readouterr().out
    db = Database.from_url(url)
    assert current_revision(db.engine) == head_revision()
    db.dispose()


def test_db_load_generates_and_stores_metrics(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = tmp_path / "small.yaml"
    cfg.write_text(CONFIG)
    url = f"sqlite:///{tmp_path / 'x.sqlite'}"
    monkeypatch.setenv("MESHSTUDY_DATA_DIR", str(tmp_path / "data"))
    assert main(["db", "upgrade", "--db", url]) == 0
    assert main(["db", "load", "--no-progress", "--db", url, str(cfg)]) == 0
    assert main(["db", "load", "--no-progress", "--db", url, str(cfg)]) == 0  # again: nothing changes
    db = Database.from_url(url)
    with db.read() as s:
        assert s.get(Study, "small") is not None
        stimuli = list(s.scalars(select(Stimulus)))
        assert sorted(x.variant for x in stimuli) == ["noise-1", "original"]
        assert all(Path(x.glb_path).is_file() and len(x.glb_sha256) == 64 for x in stimuli)
        names = set(s.scalars(select(MetricValue.name)))
        assert "ase" in names  # metric values stored with names...
        assert s.scalar(select(func.count()).select_from(MetricValue).where(MetricValue.version == "")) == 0
    db.dispose()


def test_db_load_reports_a_bad_config(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(CONFIG.replace("stated_score: 0", "stated_score: 42"))
    assert main(["db", "load", "--db", f"sqlite:///{tmp_path / 'x.sqlite'}", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "phases.training.0.stated_score: 42 is outside the scale" in err and str(cfg) in err
