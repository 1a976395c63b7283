"""Order-preserving mesh I/O.

Vertex i of the file is vertex i of the mesh: nothing is merged, dropped or reordered (trimesh's default
``process=True`` does all three). OFF and OBJ are parsed here because trimesh silently returns an empty mesh
for TAB-separated OBJ files (seen on real data) and splits vertices on ``vt``/``vn`` indices; PLY, STL and
GLB/glTF go through trimesh with ``process=False``. Polygons are triangulated as a fan from their first
corner, which is deterministic. Files are written in float64-exact text (shortest round-trip floats) so a master copy
round-trips bit for bit.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

import numpy as np

from meshstudy.errors import MeshFormatError
from meshstudy.geometry.mesh import Mesh

SUPPORTED_EXTENSIONS = (".off", ".obj", ".ply", ".stl", ".glb", ".gltf")


def _fan(polygons: list[list[int]], where: str) -> np.ndarray:
    """Triangulate polygons (lists of vertex indices) as fans from their first corner."""
    tris: list[tuple[int, int, int]] = []
    for k, poly in enumerate(polygons):
        if len(poly) < 3:
            raise MeshFormatError(f"{where}: face {k} has {len(poly)} corners; a face needs at least 3")
        first = poly[0]
        tris.extend((first, poly[j], poly[j + 1]) for j in range(1, len(poly) - 1))
    return np.array(tris, dtype=np.int64).reshape(-1, 3)


def _parse_off(text: str, where: str) -> tuple[np.ndarray, np.ndarray]:
    lines = [ln.split("#", 1)[0].split() for ln in text.splitlines()]
    tokens = [t for t in lines if t]
    if not tokens or not tokens[0][0].upper().endswith("OFF"):
        raise MeshFormatError(f"{where}: not an OFF file (the first line must be 'OFF')")
    header = tokens[0]
    rest = tokens[1:]
    if len(header) > 1:  # "OFF n m e" on one line
        counts, body = header[1:], rest
    else:
        if not rest:
            raise MeshFormatError(f"{where}: truncated OFF file: the counts line is missing")
        counts, body = rest[0], rest[1:]
    try:
        n, m = int(counts[0]), int(counts[1])
    except (ValueError, IndexError):
        raise MeshFormatError(f"{where}: the OFF counts line must be 'vertices faces edges', got {counts}") from None
    if n < 0 or m < 0:
        raise MeshFormatError(f"{where}: negative vertex or face count in the OFF header")
    if len(body) < n + m:
        raise MeshFormatError(
            f"{where}: truncated OFF file: the header announces {n} vertices and {m} faces "
            f"but only {len(body)} data lines follow"
        )
    try:
        vertices = np.array([row[:3] for row in body[:n]], dtype=np.float64).reshape(n, 3)
    except ValueError:
        bad = next(i for i, row in enumerate(body[:n]) if len(row) < 3 or not _floats(row[:3]))
        raise MeshFormatError(f"{where}: vertex {bad} is not three numbers: {' '.join(body[bad])!r}") from None
    face_rows = body[n : n + m]
    try:
        if all(len(r) >= 4 and r[0] == "3" for r in face_rows):
            faces = np.array([r[1:4] for r in face_rows], dtype=np.int64).reshape(m, 3)
        else:
            for k, r in enumerate(face_rows):
                if len(r) < 1 + int(r[0]):
                    raise MeshFormatError(
                        f"{where}: face {k} announces {r[0]} corners but lists {len(r) - 1} indices: {' '.join(r)!r}"
                    )
            faces = _fan([[int(i) for i in r[1 : 1 + int(r[0])]] for r in face_rows], where)
    except MeshFormatError:
        raise
    except ValueError:
        raise MeshFormatError(f"{where}: a face line is not 'k i1 ... ik' with integer indices") from None
    return vertices, faces


def _floats(tokens: list[str]) -> bool:
    try:
        [float(t) for t in tokens]
    except ValueError:
        return False
    return True


def _parse_obj(text: str, where: str) -> tuple[np.ndarray, np.ndarray]:
    verts: list[list[str]] = []
    polygons: list[list[int]] = []
    for lineno, line in enumerate(text.splitlines(), 1):
        parts = line.split()  # split() without argument also splits on TABs
        if not parts:
            continue
        key = parts[0]
        if key == "v":
            if len(parts) < 4:
                raise MeshFormatError(f"{where}:{lineno}: a vertex needs three coordinates: {line.strip()!r}")
            verts.append(parts[1:4])
        elif key == "f":
            try:
                idx = [int(p.split("/", 1)[0]) for p in parts[1:]]
            except ValueError:
                raise MeshFormatError(f"{where}:{lineno}: bad face indices: {line.strip()!r}") from None
            if 0 in idx:
                raise MeshFormatError(
                    f"{where}:{lineno}: OBJ vertex indices start at 1 (or count back from -1); 0 is not valid: "
                    f"{line.strip()!r}"
                )
            # OBJ indices are 1-based; negative ones count back from the last vertex read so far.
            polygons.append([i - 1 if i > 0 else len(verts) + i for i in idx])
        # vt, vn, g, o, s, usemtl, mtllib ...: ignored (materials are never opened)
    try:
        vertices = np.array(verts, dtype=np.float64).reshape(-1, 3)
    except ValueError:
        raise MeshFormatError(f"{where}: a vertex line holds something that is not a number") from None
    if polygons and all(len(p) == 3 for p in polygons):
        faces = np.array(polygons, dtype=np.int64)
    else:
        faces = _fan(polygons, where)
    return vertices, faces


def _check_gltf_references(data: bytes, where: str) -> None:
    """Refuse a .gltf whose buffers or images point outside its own folder."""
    try:
        doc = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MeshFormatError(f"{where}: not a glTF JSON file ({exc})") from None
    for kind in ("buffers", "images"):
        for item in doc.get(kind, []) or []:
            uri = str(item.get("uri", ""))
            if not uri or uri.startswith("data:"):
                continue
            if "://" in uri or uri.startswith(("/", "\\")) or ".." in Path(uri).parts or ":" in uri:
                raise MeshFormatError(
                    f"{where}: {kind} uri {uri!r} points outside the file's folder; "
                    "only relative paths inside the folder (or embedded data: URIs) are read"
                )


def _load_with_trimesh(data: bytes, ext: str, where: str, folder: Path | None) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    kwargs: dict = {}
    if ext == "gltf":
        _check_gltf_references(data, where)
        if folder is not None:
            kwargs["resolver"] = trimesh.resolvers.FilePathResolver(str(folder))
    try:
        loaded = trimesh.load(io.BytesIO(data), file_type=ext, process=False, force="mesh", **kwargs)
    except Exception as exc:  # trimesh raises many kinds on garbage
        raise MeshFormatError(f"{where}: cannot read as {ext.upper()}: {exc}") from None
    vertices = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=np.float64)
    faces = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))), dtype=np.int64)
    if ext == "ply":
        polygons = _ply_polygons(getattr(loaded, "metadata", {}))
        if polygons is not None:
            faces = polygons if polygons.dtype != object else _fan([list(map(int, p)) for p in polygons], where)
            if faces.ndim == 2 and faces.shape[1] > 3:
                faces = _fan_rows(faces)
    return vertices, faces


def _ply_polygons(metadata: dict) -> np.ndarray | None:
    """The raw face lists of a PLY as trimesh read them: (m, k) ints, or an object array of index arrays.

    trimesh triangulates PLY polygons itself, but groups the faces by corner count and splits a quad into
    (0, 1, 2), (2, 3, 0) after all the triangles: that reorders faces. Returns None if there is nothing to fix.
    """
    raw = metadata.get("_ply_raw") if isinstance(metadata, dict) else None
    if not raw or "face" not in raw:
        return None
    data = raw["face"].get("data")
    names = ("vertex_indices", "vertex_index")
    if isinstance(data, dict):
        arr = next((data[k] for k in names if k in data), None)
    elif isinstance(data, np.ndarray) and data.dtype.names:
        name = next((k for k in names if k in data.dtype.names), data.dtype.names[0])
        arr = data[name]["f1"] if data[name].dtype.names else data[name]
    else:
        return None
    if arr is None:
        return None
    arr = np.asarray(arr)
    if arr.dtype != object and (arr.ndim != 2 or arr.shape[1] == 3):
        return None  # all triangles: trimesh kept them in order
    return arr.astype(np.int64) if arr.dtype != object else arr


def _fan_rows(polygons: np.ndarray) -> np.ndarray:
    """Fan-triangulate (m, k) polygons from their first corner, polygon by polygon: (m (k - 2), 3)."""
    k = polygons.shape[1]
    tris = [np.column_stack([polygons[:, 0], polygons[:, j], polygons[:, j + 1]]) for j in range(1, k - 1)]
    return np.stack(tris, axis=1).reshape(-1, 3)


def parse_mesh(data: bytes, ext: str, name: str = "<bytes>", folder: Path | None = None) -> Mesh:
    """Parse mesh file contents; ``ext`` is the format (``off``, ``obj``, ``ply``, ``stl``, ``glb``, ``gltf``)."""
    ext = ext.lower().lstrip(".")
    if f".{ext}" not in SUPPORTED_EXTENSIONS:
        raise MeshFormatError(
            f"{name}: unsupported mesh format '.{ext}'; use one of {', '.join(SUPPORTED_EXTENSIONS)}"
        )
    if not data.strip():
        raise MeshFormatError(f"{name}: the file is empty")
    if ext in ("off", "obj"):
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            text = data.decode("latin-1")
        if "\x00" in text:
            raise MeshFormatError(f"{name}: binary data in a text {ext.upper()} file")
        vertices, faces = (_parse_off if ext == "off" else _parse_obj)(text, name)
    else:
        vertices, faces = _load_with_trimesh(data, ext, name, folder)
    if len(vertices) == 0 or len(faces) == 0:
        raise MeshFormatError(f"{name}: no triangles could be read (0 vertices or 0 faces)")
    try:
        return Mesh(vertices, faces, source=name)
    except ValueError as exc:
        raise MeshFormatError(str(exc)) from None


def load_mesh(path: str | os.PathLike[str], *, max_bytes: int | None = None) -> Mesh:
    """Load a triangle mesh from OFF, OBJ, PLY, STL, GLB or glTF, keeping vertex and face order.

    Raises :class:`MeshFormatError` naming the file and the problem (missing, too large, unreadable).
    """
    p = Path(path)
    if not p.is_file():
        raise MeshFormatError(f"{p}: no such file")
    if max_bytes is not None and p.stat().st_size > max_bytes:
        raise MeshFormatError(f"{p}: file is {p.stat().st_size} bytes, more than the limit of {max_bytes}")
    return parse_mesh(p.read_bytes(), p.suffix, name=str(p), folder=p.parent)


def off_bytes(mesh: Mesh) -> bytes:
    """The mesh as an OFF file whose coordinates read back bit for bit.

    Each float is written as Python's shortest round-trip ``repr``: twice as fast as ``%.17g`` through
    ``np.savetxt`` and about 30 % smaller, which matters because writing masters dominates stimulus generation.
    """
    v = "\n".join(f"{a!r} {b!r} {c!r}" for a, b, c in mesh.vertices.tolist())
    f = "\n".join(f"3 {a} {b} {c}" for a, b, c in mesh.faces.tolist())
    return f"OFF\n{mesh.n_vertices} {mesh.n_faces} 0\n{v}\n{f}\n".encode("ascii")


def obj_bytes(mesh: Mesh) -> bytes:
    """The mesh as an OBJ file (1-based indices), float64-exact like :func:`off_bytes`."""
    v = "\n".join(f"v {a!r} {b!r} {c!r}" for a, b, c in mesh.vertices.tolist())
    f = "\n".join(f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces.tolist())
    return f"{v}\n{f}\n".encode("ascii")


def save_mesh(mesh: Mesh, path: str | os.PathLike[str]) -> Path:
    """Write ``mesh`` to ``path``; the format follows the extension.

    OFF and OBJ are float64-exact (shortest round-trip floats), the right choice for master copies; PLY and
    STL go through trimesh; GLB through :func:`meshstudy.geometry.gltf.to_glb` (float32, for the viewer).
    """
    p = Path(path)
    ext = p.suffix.lower()
    if ext == ".off":
        p.write_bytes(off_bytes(mesh))
    elif ext == ".obj":
        p.write_bytes(obj_bytes(mesh))
    elif ext == ".glb":
        from meshstudy.geometry.gltf import to_glb

        p.write_bytes(to_glb(mesh.vertices, mesh.faces))
    elif ext in (".ply", ".stl"):
        import trimesh

        tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
        data = tm.export(file_type=ext[1:])
        p.write_bytes(data if isinstance(data, bytes) else str(data).encode())
    else:
        raise MeshFormatError(f"{p}: cannot write '{ext}'; use one of .off, .obj, .ply, .stl, .glb")
    return p
