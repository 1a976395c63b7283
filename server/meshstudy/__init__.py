"""meshstudy: perception studies of small visual differences between conforming 3D meshes.

The layers (see README and DESIGN): ``geometry`` (mesh type, I/O, conformity, adjacency, normals, GLB),
``metrics`` (ASE and baselines), ``distortions``, ``shapes``, ``stats``, ``studies``, ``db``, ``services``,
``api``, ``reports`` and the command line in ``cli``.
"""

__version__ = "0.1.0"
