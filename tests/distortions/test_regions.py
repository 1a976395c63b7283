"""Regions: the vertex masks a distortion is restricted to."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import BaseModel

from meshstudy.distortions.regions import (
    WHOLE,
    BallRegion,
    Region,
    RegionError,
    RoughnessRegion,
    as_region,
    parse_region,
    region_mask,
    roughness_thirds,
)
from meshstudy.errors import MeshstudyError
from tests.distortions.meshes import bumpy_plane, sphere


def test_whole_is_every_vertex() -> None:
    v, f = sphere(2)
    assert region_mask(v, f, WHOLE).all()
    assert region_mask(v, f, None).all()
    assert region_mask(v, f, "whole").shape == (len(v),)


def test_thirds_partition_the_referenced_vertices() -> None:
    v, f = sphere(3)
    masks = [region_mask(v, f, t) for t in ("smooth", "intermediate", "rough")]
    total = np.sum(masks, axis=0)
    assert (total == 1).all()  # a partition
    sizes = [int(m.sum()) for m in masks]
    assert max(sizes) - min(sizes) <= 1


def test_rough_third_is_where_the_bumps_are() -> None:
    v, f = bumpy_plane(30)
    rough = region_mask(v, f, {"kind": "roughness", "third": "rough"})
    smooth = region_mask(v, f, "smooth")
    bumpy_side = v[:, 0] > 0.5
    # nearly all of the rough third lies on the bumpy half, nearly all the smooth third on the flat half
    assert bumpy_side[rough].mean() > 0.9
    assert (~bumpy_side[smooth]).mean() > 0.9


def test_unreferenced_vertices_are_in_no_third() -> None:
    v, f = sphere(1)
    v = np.vstack([v, [[5.0, 5.0, 5.0]]])
    thirds = roughness_thirds(v, f)
    assert thirds[-1] == -1
    assert (thirds[:-1] >= 0).all()


def test_ball_by_vertex_and_by_point() -> None:
    v, f = sphere(3)
    diag = np.linalg.norm(v.max(0) - v.min(0))
    m = region_mask(v, f, {"kind": "ball", "center": 7, "radius": 0.2})
    d = np.linalg.norm(v - v[7], axis=1)
    assert np.array_equal(m, d <= 0.2 * diag)
    assert 0 < m.sum() < len(v)
    p = region_mask(v, f, BallRegion(center=(0.0, 0.0, 1.0), radius=0.3))
    assert np.array_equal(p, np.linalg.norm(v - [0, 0, 1], axis=1) <= 0.3 * diag)


def test_ball_errors_say_what_to_fix() -> None:
    v, f = sphere(1)
    with pytest.raises(RegionError, match=r"centre vertex 999 does not exist; the mesh has vertices 0\.\.41"):
        region_mask(v, f, {"kind": "ball", "center": 999, "radius": 0.1})
    with pytest.raises(RegionError, match="no vertex lies within"):
        region_mask(v, f, {"kind": "ball", "center": [10.0, 10.0, 10.0], "radius": 0.01})
    with pytest.raises(MeshstudyError, match="radius"):
        as_region({"kind": "ball", "center": 0, "radius": -1})


def test_inputs_not_mutated() -> None:
    v, f = sphere(2)
    v0, f0 = v.copy(), f.copy()
    v.flags.writeable = False
    f.flags.writeable = False
    for r in ("whole", "rough", {"kind": "ball", "center": 0, "radius": 0.3}):
        region_mask(v, f, r)
    assert np.array_equal(v, v0) and np.array_equal(f, f0)


def test_region_in_a_pydantic_model_accepts_shorthands() -> None:
    class Variant(BaseModel):
        region: Region = WHOLE

    assert Variant.model_validate({}).region == WHOLE
    assert Variant.model_validate({"region": "rough"}).region == RoughnessRegion(third="rough")
    ball = Variant.model_validate({"region": {"kind": "ball", "center": [0, 0, 1], "radius": 0.1}}).region
    assert isinstance(ball, BallRegion) and ball.center == (0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="unknown region 'bumpy'"):
        Variant.model_validate({"region": "bumpy"})
    # the model round-trips through JSON (stored with every stimulus)
    again = Variant.model_validate_json(Variant(region=ball).model_dump_json())
    assert again.region == ball


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("whole", WHOLE),
        ("Rough", RoughnessRegion(third="rough")),
        ("ball:12:0.15", BallRegion(center=12, radius=0.15)),
        ("ball:0,0.5,1:0.2", BallRegion(center=(0.0, 0.5, 1.0), radius=0.2)),
    ],
)
def test_parse_region(text: str, expected: object) -> None:
    assert parse_region(text) == expected


@pytest.mark.parametrize("text", ["bumpy", "ball:1", "ball:a:0.1", "ball:1,2:0.1", "ball:3:0"])
def test_parse_region_rejects(text: str) -> None:
    with pytest.raises(RegionError, match="region"):
        parse_region(text)
