"""Meshes as arrays: the mesh type, order-preserving I/O, conformity, adjacency, normals, GLB export."""

from meshstudy.geometry.conformity import check_conforming
from meshstudy.geometry.io import SUPPORTED_EXTENSIONS, load_mesh, save_mesh
from meshstudy.geometry.mesh import Mesh
from meshstudy.geometry.normals import face_normals, vertex_normals

__all__ = [
    "SUPPORTED_EXTENSIONS",
    "Mesh",
    "check_conforming",
    "face_normals",
    "load_mesh",
    "save_mesh",
    "vertex_normals",
]
