"""The models-and-variants schema: what it accepts, and errors that name the file, the field and the fix."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from meshstudy.errors import ConfigError
from meshstudy.studies.config import load_study_config, parse_study_config
from meshstudy.studies.stimuli import MODELS_DIR_ENV, check_files, models_dir_from_env


def config(models: list[dict[str, Any]]) -> dict[str, Any]:
    return {"id": "t", "title": "T", "models": models}


def king(*variants: dict[str, Any]) -> dict[str, Any]:
    return {"id": "king", "shape": "chess_king", "variants": list(variants)}


def error_of(data: dict[str, Any]) -> str:
    with pytest.raises(ConfigError) as info:
        parse_study_config(data, "study.yaml")
    return str(info.value)


def test_a_valid_config_and_its_stimulus_ids() -> None:
    cfg = parse_study_config(
        config([king(
            {"id": "noise-1", "distortion": "noise", "params": {"amplitude": 0.001}, "seed": 3, "region": "rough"},
            {"id": "smoothed", "after": "noise-1", "distortion": "laplacian"},
        )]),
        "study.yaml",
    )
    model = cfg.models[0]
    assert model.stimulus_ids() == ["king--original", "king--noise-1", "king--smoothed"]
    assert model.variants[0].region is not None and model.variants[0].region.kind == "roughness"
    assert model.variants[0].resolved_family() == "noise"
    # every parameter is stored, defaults included
    assert model.variants[0].full_params()["direction"] == "normal"
    assert cfg.source == "study.yaml"


def test_unknown_distortion_names_the_field_and_the_known_names() -> None:
    msg = error_of(config([king({"id": "a", "distortion": "blur"})]))
    assert msg.startswith("study.yaml: models.0.variants.0.distortion: unknown distortion 'blur'")
    assert "known distortions:" in msg and "noise" in msg


def test_bad_params_go_through_the_distortions_own_validation() -> None:
    msg = error_of(config([king({"id": "a", "distortion": "noise", "params": {"amplitude": 5, "colour": 1}})]))
    assert "study.yaml: models.0.variants.0.params:" in msg
    assert "amplitude" in msg and "colour" in msg
    assert "Allowed parameters" in msg


def test_duplicate_ids() -> None:
    msg = error_of(config([king({"id": "a", "distortion": "noise"}, {"id": "a", "distortion": "noise"})]))
    assert "models.0" in msg and "'a' is the id of both variants.0 and variants.1" in msg and "rename" in msg
    msg = error_of(config([king(), king()]))
    assert "'king' is the id of both models.0 and models.1" in msg


def test_original_is_reserved() -> None:
    msg = error_of(config([king({"id": "original", "distortion": "noise"})]))
    assert "models.0.variants.0.id" in msg and "reserved" in msg


@pytest.mark.parametrize(
    ("model", "expected"),
    [
        ({"id": "m"}, "exactly one of 'shape' (a builtin shape) or 'file'"),
        ({"id": "m", "shape": "blob", "file": "x.off"}, "got shape and file"),
        ({"id": "m", "shape": "queen"}, "models.0.shape: unknown shape 'queen'; known shapes:"),
        ({"id": "bad--id", "shape": "blob"}, "models.0.id: String should match pattern"),
        ({"id": "m", "shape": "blob", "variants": [{"id": "v"}]}, "exactly one of 'distortion'"),
        ({"id": "m", "shape": "blob", "variants": [{"id": "v", "file": "x.off", "seed": 2, "family": "w"}]},
         "seed only apply to a distortion"),
        ({"id": "m", "shape": "blob", "variants": [{"id": "v", "file": "x.off"}]}, "needs 'family'"),
        ({"id": "m", "shape": "blob", "variants": [{"id": "v", "distortion": "noise", "region": "bumpy"}]},
         "models.0.variants.0.region"),
        ({"id": "m", "shape": "blob", "variants": [{"id": "v", "distortion": "noise", "after": "w"}]},
         "variants.0.after: 'w' is not the id of an earlier variant"),
        ({"id": "m", "shape": "blob", "variants": [{"id": "v", "distortion": "noise", "seed": -1}]},
         "models.0.variants.0.seed"),
    ],
)
def test_mistakes_are_named(model: dict[str, Any], expected: str) -> None:
    msg = error_of(config([model]))
    assert msg.startswith("study.yaml: ")
    assert expected in msg


def test_missing_files_name_the_field_where_it_looked_and_the_fix(tmp_path: Path) -> None:
    cfg = parse_study_config(
        config([{"id": "horse", "file": "horse.off", "variants": [{"id": "w", "file": "w.off", "family": "wm"}]}]),
        "study.yaml",
    )
    with pytest.raises(ConfigError) as info:
        check_files(cfg.models, source="study.yaml", base_dir=tmp_path, models_dir=None)
    msg = str(info.value)
    assert msg.startswith("study.yaml: models.0.file: file 'horse.off' not found")
    assert str(tmp_path / "horse.off") in msg and "--models-dir" in msg and MODELS_DIR_ENV in msg

    models = tmp_path / "models"
    models.mkdir()
    (models / "horse.off").write_text("OFF\n")
    with pytest.raises(ConfigError, match=r"models\.0\.variants\.0\.file: file 'w\.off' not found"):
        check_files(cfg.models, source="study.yaml", base_dir=tmp_path, models_dir=models)
    (tmp_path / "w.off").write_text("OFF\n")  # beside the config
    check_files(cfg.models, source="study.yaml", base_dir=tmp_path, models_dir=models)


def test_models_dir_from_option_or_environment(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv(MODELS_DIR_ENV, raising=False)
    assert models_dir_from_env(None) is None
    monkeypatch.setenv(MODELS_DIR_ENV, str(tmp_path))
    assert models_dir_from_env(None) == tmp_path
    assert models_dir_from_env("elsewhere") == Path("elsewhere")  # the option wins


def test_yaml_loader_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("id: s\ntitle: S\nmodels:\n  - {id: m, shape: blob, variants: [{id: v, distortion: nois}]}\n")
    with pytest.raises(ConfigError, match=rf"^{path}: models\.0\.variants\.0\.distortion: unknown distortion 'nois'"):
        load_study_config(path)
