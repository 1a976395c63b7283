"""The paper's Table 5 on a real horse: ASE after the Laplacian filter vs the Gaussian (bilateral) filter.

Bian, Hu, Martin (2009), demonstration II, Table 5 (P x 1e-5, horse of 10,024 faces): Laplacian (lambda 0.6)
1 / 3 / 10 times: 14,360 / 16,874 / 22,903; Gaussian (Jones et al., sigma_f 0.7, sigma_g 0.3): 12,714 /
12,907 / 13,314. What is checked here is the paper's qualitative claim, not its numbers (see the note of
issue 3 for the figures on these meshes): the Laplacian's ASE grows with the iterations, exceeds the Gaussian
filter's at every count, and grows more from 1 to 10 in absolute terms. The real meshes are read from
../shared/data (skipped with the reason when absent).
"""

from __future__ import annotations

import pytest

from meshstudy.distortions import get
from meshstudy.distortions._mesh_ops import mean_edge_length
from meshstudy.geometry import load_mesh
from meshstudy.metrics import Reference
from tests.conftest import shared_file

COUNTS = (1, 3, 10)


@pytest.mark.slow
@pytest.mark.shared_data
@pytest.mark.parametrize("model", ["models/horse_vhacd.off", "models/horse_alecjacobson.ply"])
def test_table5_laplacian_grows_and_exceeds_gaussian(model: str) -> None:
    mesh = load_mesh(shared_file(model))
    v, f = mesh.vertices, mesh.faces
    ref = Reference(v, f)
    laplacian = get("laplacian")
    gaussian = get("bilateral")
    # k = 1, 3, 10 filterings, each count continuing from the previous one (10 passes, not 14): Laplacian
    # iterations are synchronous repeats, and the bilateral filter re-applied to its own output keeps the
    # sigmas measured on the original (0.7 and 0.3 of its mean edge length), as iterations=k does.
    e = mean_edge_length(v, f)
    lap, gau = [], []
    x_lap, x_gau, done = v, v, 0
    for k in COUNTS:
        x_lap = laplacian.apply(x_lap, f, {"lambda": 0.6, "iterations": k - done})
        sigmas = {"sigma_f": 0.7 * e, "sigma_g": 0.3 * e, "units": "model"}
        x_gau = gaussian.apply(x_gau, f, {**sigmas, "iterations": k - done})
        done = k
        lap.append(ref.compute(x_lap, ["ase"])["ase"])
        gau.append(ref.compute(x_gau, ["ase"])["ase"])
    print(f"{model}: ASE x 1e5 Laplacian {[round(x * 1e5) for x in lap]}, Gaussian {[round(x * 1e5) for x in gau]}")
    assert lap[0] < lap[1] < lap[2]
    assert all(a > b for a, b in zip(lap, gau, strict=True))
    assert lap[2] - lap[0] > gau[2] - gau[0]
