"""Conformity between a reference and a distorted mesh: exact messages for every way it can fail."""

from __future__ import annotations

import numpy as np
import pytest

from meshstudy.errors import NonConformingError
from meshstudy.geometry import Mesh, check_conforming, load_mesh
from meshstudy.geometry.conformity import conformity_problem
from tests.conftest import shared_file
from tests.metrics.meshes import sphere

V, F = sphere(1)
REF = Mesh(V, F, source="ref.off")


def test_same_faces_conform():
    check_conforming(REF, Mesh(V * 1.1, F, source="dist.off"))
    assert conformity_problem(REF, Mesh(V, F)) is None


def test_cyclically_relabelled_corners_conform():
    check_conforming(REF, Mesh(V, np.roll(F, 1, axis=1), source="dist.off"))


def test_vertex_count_differs():
    dist = Mesh(np.vstack([V, V[:1]]), F, source="dist.off")
    with pytest.raises(NonConformingError) as info:
        check_conforming(REF, dist)
    msg = str(info.value)
    assert msg.startswith("dist.off does not conform to ref.off: 43 vertices vs 42")
    assert "re-indexed on export" in msg and "process=False" in msg and "hausdorff" in msg


def test_face_count_differs():
    dist = Mesh(V, F[:-2], source="dist.off")
    with pytest.raises(NonConformingError, match=r"dist.off does not conform to ref.off: 78 faces vs 80 .*"
                                                 r"simplification or remeshing.*hausdorff"):
        check_conforming(REF, dist)


def test_reordered_faces_name_the_first_differing_face():
    f = F.copy()
    f[[5, 9]] = f[[9, 5]]
    with pytest.raises(NonConformingError) as info:
        check_conforming(REF, Mesh(V, f, source="dist.off"))
    msg = str(info.value)
    assert "2 of 80 faces differ, the first is face 5" in msg
    assert f"{F[5].tolist()} in the reference but {F[9].tolist()} in the distorted mesh" in msg
    assert "the same triangles in another order" in msg


def test_flipped_face_is_not_a_relabelling():
    f = F.copy()
    f[3] = f[3, ::-1]
    with pytest.raises(NonConformingError, match="1 of 80 faces differ, the first is face 3"):
        check_conforming(REF, Mesh(V, f, source="dist.off"))


def test_other_connectivity_gets_the_reindexing_hint():
    f = F.copy()
    f[7] = [0, 1, 41]
    with pytest.raises(NonConformingError, match=r"the first is face 7.*connectivity differs.*re-indexed"):
        check_conforming(REF, Mesh(V, f, source="dist.off"))


def test_real_pair_conforms_and_a_shuffled_copy_does_not():
    ref = load_mesh(shared_file("pairs/bimba_original.off"))
    dist = load_mesh(shared_file("pairs/bimba_deformed.obj"))
    check_conforming(ref, dist)
    perm = np.random.default_rng(0).permutation(dist.n_faces)
    with pytest.raises(NonConformingError, match="same triangles in another order"):
        check_conforming(ref, Mesh(dist.vertices, dist.faces[perm], source="shuffled.obj"))
