"""Browser tests: a real headless Chromium (never downloaded: /usr/bin/chromium), the flags of TOOLCHAIN.md.

Fixtures:
- ``browser_type_launch_args`` (session): the pytest-playwright override.
- ``static_server`` (session): a tiny HTTP server of web/ (at /web/), tests/web/harness.html and GLBs
  made with ``meshstudy.geometry.gltf.to_glb`` from analytic meshes (at /glb/<name>.glb).
"""

from __future__ import annotations

import shutil
import threading
from collections.abc import Iterator
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
WEB = REPO / "web"
HERE = Path(__file__).resolve().parent
CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]


@pytest.fixture(scope="session")
def browser_type_launch_args(browser_type_launch_args: dict[str, Any]) -> dict[str, Any]:
    if not CHROMIUM.is_file():
        pytest.skip(f"{CHROMIUM} not found: apt-get install -y chromium (never 'playwright install')")
    return {**browser_type_launch_args, "executable_path": str(CHROMIUM), "args": CHROMIUM_FLAGS, "headless": True}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if "page" in getattr(item, "fixturenames", ()) or "browser" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.browser)


def analytic_meshes() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Small meshes with known shapes: a subdivided icosphere and a bumpy copy of it (same faces)."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    v = np.asarray(sphere.vertices, dtype=np.float64)
    f = np.asarray(sphere.faces, dtype=np.int64)
    bumpy = v * (1.0 + 0.08 * np.sin(5 * v[:, [0]]) * np.cos(4 * v[:, [1]]))
    torus = trimesh.creation.torus(major_radius=1.0, minor_radius=0.35, major_sections=48, minor_sections=24)
    return {
        "sphere": (v, f),
        "bumpy": (bumpy, f),
        "torus": (np.asarray(torus.vertices, np.float64), np.asarray(torus.faces, np.int64)),
    }


@pytest.fixture(scope="session")
def glb_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from meshstudy.geometry.gltf import to_glb

    out = tmp_path_factory.mktemp("glb")
    for name, (v, f) in analytic_meshes().items():
        (out / f"{name}.glb").write_bytes(to_glb(v, f))
    return out


class _Handler(SimpleHTTPRequestHandler):
    roots: ClassVar[dict[str, Path]] = {}

    def translate_path(self, path: str) -> str:
        path = path.split("?", 1)[0].split("#", 1)[0]
        for prefix, root in self.roots.items():
            if path.startswith(prefix):
                rel = path[len(prefix):].lstrip("/")
                target = (root / rel).resolve()
                if root.resolve() in target.parents or target == root.resolve():
                    return str(target)
        return str(HERE / "__nothing__")

    def log_message(self, format: str, *args: Any) -> None:
        pass


@pytest.fixture(scope="session")
def static_server(glb_dir: Path) -> Iterator[str]:
    """Base URL of a loopback server: /web/ -> web/, /tests/web/harness.html, /glb/<name>.glb."""
    handler = type("Handler", (_Handler,), {"roots": {"/web/": WEB, "/glb/": glb_dir, "/tests/web/": HERE}})
    handler.extensions_map = {**SimpleHTTPRequestHandler.extensions_map, ".js": "text/javascript",
                              ".mjs": "text/javascript", ".glb": "model/gltf-binary"}
    server = ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


def have_node() -> bool:
    return shutil.which("node") is not None
