"""Every shipped study config validates, and its regions and files fit the meshes they name."""

from __future__ import annotations

from pathlib import Path

import pytest

from meshstudy.distortions.regions import region_mask
from meshstudy.geometry.io import load_mesh
from meshstudy.shapes import get as get_shape
from meshstudy.studies.config import StudyConfig, load_study_config
from meshstudy.studies.stimuli import check_files, resolve_model_file
from tests.conftest import SHARED_DATA

REPO = Path(__file__).resolve().parents[2]
CONFIGS = sorted((REPO / "study_configs").glob("*.yaml"))
MODELS = SHARED_DATA / "models"


def test_the_promised_configs_are_there() -> None:
    assert {"demo.yaml", "paper-2009.yaml", "filters-2009.yaml"} <= {p.name for p in CONFIGS}


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_config_validates(path: Path) -> None:
    cfg = load_study_config(path)
    needs_files = any(m.file for m in cfg.models)
    if needs_files and not MODELS.is_dir():
        pytest.skip(f"{path.name} reads models from {MODELS}, which is absent (set MESHSTUDY_SHARED_DATA)")
    check_files(cfg.models, source=str(path), base_dir=path.parent, models_dir=MODELS)
    for i, model in enumerate(cfg.models):
        if model.shape:
            mesh = get_shape(model.shape)()
        else:
            mesh = load_mesh(resolve_model_file(cfg.models, i, source=str(path), base_dir=path.parent,
                                                models_dir=MODELS))
        for variant in model.variants:
            variant.full_params()
            if variant.region is not None:  # every region holds vertices of this mesh (and not all of them)
                mask = region_mask(mesh.vertices, mesh.faces, variant.region)
                assert 0 < mask.sum() < mesh.n_vertices, (model.id, variant.id)


def _load(name: str) -> StudyConfig:
    return load_study_config(REPO / "study_configs" / name)


def test_demo_needs_no_file_and_is_small() -> None:
    cfg = _load("demo.yaml")
    assert all(m.shape and not m.file for m in cfg.models)
    assert all(not v.file for m in cfg.models for v in m.variants)
    assert len(cfg.models) == 2
    assert sum(len(m.stimulus_ids()) for m in cfg.models) == 14
    for m in cfg.models:
        assert {v.distortion for v in m.variants} == {"tsq", "noise"}


def test_paper_2009_is_experiment_one() -> None:
    cfg = _load("paper-2009.yaml")
    assert [(m.id, m.shape, m.file) for m in cfg.models] == [
        ("horse", None, "horse_vhacd.off"), ("king", "chess_king", None)
    ]
    for m in cfg.models:
        tsq = [v for v in m.variants if v.distortion == "tsq"]
        noise = [v for v in m.variants if v.distortion == "noise"]
        assert len(tsq) == 7 and len(noise) == 7 and len(m.variants) == 14
        # different parts and different amounts of data; different amounts and places
        assert len({repr(v.region) for v in tsq}) == 7
        data = {(v.params.get("message"), v.params.get("message_hex"), v.params.get("primitives")) for v in tsq}
        assert len(data) >= 5
        assert len({v.params["amplitude"] for v in noise}) >= 5 and len({repr(v.region) for v in noise}) >= 5
        assert len({v.seed for v in m.variants}) == 14


def test_filters_2009_is_demonstration_two() -> None:
    cfg = _load("filters-2009.yaml")
    (horse,) = cfg.models
    assert horse.file == "horse_vhacd.off"
    by_id = {v.id: v for v in horse.variants}
    assert by_id["noisy"].distortion == "noise"
    for start in ("", "noisy-"):
        for kind, name in (("laplacian", "laplacian"), ("gaussian", "bilateral")):
            for k in (1, 3, 10):
                v = by_id[f"{start}{kind}-{k}"]
                assert v.distortion == name and v.params["iterations"] == k
                assert v.after == ("noisy" if start else None)
    assert by_id["laplacian-1"].full_params()["lambda"] == 0.6  # stored under its public name
    params = by_id["gaussian-3"].full_params()
    assert (params["sigma_f"], params["sigma_g"], params["units"]) == (0.7, 0.3, "mean_edge")
