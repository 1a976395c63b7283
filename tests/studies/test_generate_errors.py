"""`meshstudy generate` with mistakes: one line on stderr naming the file, the field and the fix; exit 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from meshstudy.cli import main
from meshstudy.errors import ConfigError
from meshstudy.geometry.io import save_mesh
from meshstudy.geometry.mesh import Mesh
from meshstudy.shapes import get as get_shape
from meshstudy.studies.generate import generate_study
from meshstudy.studies.stimuli import MODELS_DIR_ENV


def run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(["generate", *args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    assert lines[0].startswith("meshstudy generate: error: ")
    return lines[0]


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_a_typo_in_a_distortion_name(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = write(
        tmp_path / "s.yaml",
        "id: s\ntitle: S\nmodels:\n  - {id: m, shape: blob, variants: [{id: v, distortion: nosie}]}\n",
    )
    code, _, err = run_cli([str(cfg), "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    line = one_error_line(err)
    assert f"{cfg}: models.0.variants.0.distortion: unknown distortion 'nosie'" in line
    assert "known distortions:" in line and "noise" in line  # the fix: the names to choose from
    assert not (tmp_path / "out").exists()  # nothing made from a broken config


def test_a_model_file_that_is_nowhere(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv(MODELS_DIR_ENV, raising=False)
    cfg = write(tmp_path / "s.yaml", "id: s\ntitle: S\nmodels:\n  - {id: horse, file: horse_vhacd.off}\n")
    code, _, err = run_cli([str(cfg), "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    line = one_error_line(err)
    assert f"{cfg}: models.0.file: file 'horse_vhacd.off' not found" in line
    assert "--models-dir" in line and MODELS_DIR_ENV in line

    models = tmp_path / "models"
    models.mkdir()
    save_mesh(get_shape("bracket")(), models / "horse_vhacd.off")  # any mesh will do under that name
    code, out, err = run_cli([str(cfg), "--out", str(tmp_path / "out"), "--models-dir", str(models)], capsys)
    assert code == 0, err
    assert "s: 1 stimuli from 1 model" in out


def test_bad_parameters_and_bad_options(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = write(
        tmp_path / "s.yaml",
        "id: s\ntitle: S\nmodels:\n  - {id: m, shape: blob, variants: [{id: v, distortion: noise, "
        "params: {amplitude: -1}}]}\n",
    )
    code, _, err = run_cli([str(cfg)], capsys)
    assert code == 2
    line = one_error_line(err)
    assert "models.0.variants.0.params:" in line and "amplitude" in line and "Allowed parameters" in line
    with pytest.raises(SystemExit) as info:
        main(["generate", str(cfg), "--workers", "0"])
    assert info.value.code == 2 and "at least 1 process" in capsys.readouterr().err


def test_a_region_that_does_not_fit_the_mesh(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = write(
        tmp_path / "s.yaml",
        "id: s\ntitle: S\nmodels:\n  - {id: m, shape: bracket, variants: [{id: v, distortion: noise, "
        "region: {kind: ball, center: 999999, radius: 0.1}}]}\n",
    )
    code, _, err = run_cli([str(cfg), "--out", str(tmp_path / "out"), "--workers", "1"], capsys)
    assert code == 2
    line = one_error_line(err)
    assert f"{cfg}: models.0.variants.0.region:" in line and "999999" in line
    assert not (tmp_path / "out").exists()  # checked before anything is made


def _file_variant_config(tmp_path: Path, reference: Mesh, variant: Mesh) -> Path:
    save_mesh(reference, tmp_path / "ref.off")
    save_mesh(variant, tmp_path / "marked.off")
    return write(
        tmp_path / "s.yaml",
        "id: s\ntitle: S\nmodels:\n  - id: m\n    file: ref.off\n    variants:\n"
        "      - {id: marked, file: marked.off, family: watermark}\n",
    )


def test_a_conforming_file_variant_is_scored(tmp_path: Path) -> None:
    ref = get_shape("bracket")()
    moved = ref.vertices.copy()
    moved[:10] *= 1.01
    cfg = _file_variant_config(tmp_path, ref, ref.with_vertices(moved))
    manifest = generate_study(cfg, out_dir=tmp_path / "out", workers=1, progress=False)
    s = manifest.stimulus("m--marked")
    assert s.family == "watermark" and s.source_file == "marked.off" and s.distortion is None
    assert s.metrics["ase"]["value"] is not None and s.metrics["ase"]["value"] > 0


def test_a_file_variant_with_other_faces_says_what_differs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ref = get_shape("bracket")()
    faces = ref.faces.copy()
    faces[[5, 6]] = faces[[6, 5]]  # two faces swapped: the same triangles in another order
    cfg = _file_variant_config(tmp_path, ref, Mesh(ref.vertices, faces))
    code, _, err = run_cli([str(cfg), "--out", str(tmp_path / "out")], capsys)
    assert code == 2
    line = one_error_line(err)
    assert f"{cfg}: models.0.variants.0.file:" in line
    assert "the first is face 5" in line and "another order" in line
    assert "must have the same vertices" in line


def test_a_file_variant_with_fewer_vertices_says_how_many(tmp_path: Path) -> None:
    ref = get_shape("bracket")()
    # drop the last vertex and every face that uses it
    keep = ~(ref.faces == ref.n_vertices - 1).any(axis=1)
    cfg = _file_variant_config(tmp_path, ref, Mesh(ref.vertices[:-1], ref.faces[keep]))
    with pytest.raises(ConfigError) as info:
        generate_study(cfg, out_dir=tmp_path / "out", progress=False)
    msg = str(info.value)
    assert "models.0.variants.0.file" in msg
    assert f"{ref.n_vertices - 1} vertices vs {ref.n_vertices}" in msg
    assert np.all(ref.faces >= 0)  # the reference was not touched
