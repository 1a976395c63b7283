"""``meshstudy report``: its outputs (in process, through ``cli.main``, to keep the suite fast), and one-line
errors with exit status 2 (as a user sees them: in a subprocess, plus in process for the rest)."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from meshstudy import cli
from meshstudy.db.engine import Database
from meshstudy.db.migrate import upgrade
from tests.db.factories import make_study
from tests.reports.simulate import simulate_study


@pytest.fixture(scope="module")
def study_db(tmp_path_factory: pytest.TempPathFactory) -> str:
    """A SQLite file with a small rated study 'sim' and a study 'demo' without ratings."""
    tmp = tmp_path_factory.mktemp("cli")
    url = f"sqlite:///{tmp / 'cli.sqlite'}"
    db = Database.from_url(url)
    upgrade(db.engine)
    simulate_study(db, tmp, models=("king",), families={"noise": 4}, metrics=("ase",))
    make_study(db, tmp)
    db.dispose()
    return url


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "meshstudy", "report", *args], capture_output=True, text=True,
                          timeout=120)


class Ran:
    def __init__(self, returncode: int, stdout: str, stderr: str) -> None:
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


@pytest.fixture
def main(capsys: pytest.CaptureFixture[str]) -> Callable[..., Ran]:
    """``meshstudy report ARGS`` in this process."""

    def call(*args: str) -> Ran:
        capsys.readouterr()
        try:
            code = cli.main(["report", *args])
        except SystemExit as exc:  # argparse's errors
            code = int(exc.code or 0)
        captured = capsys.readouterr()
        return Ran(code, captured.out, captured.err)

    return call


def test_csv_and_json_go_to_stdout(study_db: str, main: Callable[..., Ran]) -> None:
    out = main("sim", "--db", study_db, "--format", "csv", "--resamples", "100")
    assert out.returncode == 0, out.stderr
    rows = list(csv.DictReader(io.StringIO(out.stdout)))
    assert len(rows) == 5 and {r["variant"] for r in rows} == {"original", "noise-1", "noise-2", "noise-3", "noise-4"}
    corr = main("sim", "--db", study_db, "--format", "csv", "--table", "correlations", "--resamples", "100")
    assert corr.returncode == 0 and corr.stdout.startswith("metric,version,model,family,n,pearson")
    js = main("sim", "--db", study_db, "--format", "json", "--screening", "none", "--zscore", "--resamples", "100")
    data = json.loads(js.stdout)
    assert data["options"]["screening"] == "none" and data["options"]["zscore"] is True
    assert data["counts"]["observers"] == 31 and data["counts"]["observers_rejected"] == 0


def test_html_goes_to_a_file_named_after_the_study_and_says_where(
    study_db: str, tmp_path: Path, main: Callable[..., Ran], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    out = main("sim", "--db", study_db, "--resamples", "100")
    assert out.returncode == 0, out.stderr
    page = (tmp_path / "sim-report.html").read_text(encoding="utf-8")
    assert page.startswith("<!doctype html>") and "<svg" in page
    assert out.stdout == "" and "wrote sim-report.html" in out.stderr
    target = tmp_path / "sureal.json"
    sureal = main("sim", "--db", study_db, "--format", "sureal", "-o", str(target), "--resamples", "100")
    assert sureal.returncode == 0 and json.loads(target.read_text())["dataset_name"] == "sim"


def test_default_database_comes_from_the_environment(
    study_db: str, main: Callable[..., Ran], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("MESHSTUDY_DATABASE_URL", study_db)
    out = main("sim", "--format", "json", "--resamples", "100")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["study_id"] == "sim"


@pytest.mark.parametrize(("args", "message"), [
    (("nope",), "no study 'nope'"),
    (("demo",), "study 'demo' has no trial ratings yet"),
    (("sim", "--format", "pdf"), "argument --format: invalid choice: 'pdf'"),
    (("sim", "--resamples", "5"), "use at least 100 bootstrap resamples"),
])
def test_user_mistakes_are_one_line_and_exit_2(
    study_db: str, args: tuple[str, ...], message: str, main: Callable[..., Ran]
) -> None:
    out = main(*args, "--db", study_db)
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and message in out.stderr and "Traceback" not in out.stderr
    assert out.stdout == ""


def test_as_a_user_sees_them_in_a_subprocess(study_db: str) -> None:
    out = run("nope", "--db", study_db)
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr == (
        "meshstudy report: error: no study 'nope': see 'GET /api/admin/studies' or the configs loaded\n")


def test_a_missing_database_file_is_not_created(tmp_path: Path, main: Callable[..., Ran]) -> None:
    missing = tmp_path / "none" / "x.sqlite"
    out = main("sim", "--db", f"sqlite:///{missing}")
    assert out.returncode == 2 and out.stderr.count("\n") == 1
    assert f"no database at {missing}" in out.stderr
    assert not missing.parent.exists()
