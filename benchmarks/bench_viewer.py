"""Speed of the study page's viewer in headless Chromium: a trial's start to both meshes drawn, and frame
time while rotating, for a pair of Happy Buddha meshes (59,589 faces): target < 1 s to both drawn.

The pair is the Happy Buddha and a copy with seeded noise along the normals (the same faces, as in a
study), both converted with ``meshstudy.geometry.gltf.to_glb`` (positions, normals). The page is
tests/web/harness.html: the real ``PairViewer`` of web/js/viewer.js with the paper's rendering, at
1280x1024 (the paper's screen), served over loopback HTTP. Measured, each REPEATS times, median printed:

- ``start -> both drawn``: ``viewer.show()`` of the pair (two GLB fetches, parse, GPU upload, first frame,
  then a 1-pixel readPixels so SwiftShader has really finished), fresh URLs each time (no HTTP cache);
- ``frame while rotating``: one rotation step of the shared camera + the render of both views + readPixels
  (the CPU cost of a frame on SwiftShader), over FRAMES steps; and the rAF-paced frame interval while
  rotating every frame (what the participant sees, capped by the display rate);
- the same for a baseline pair measured in the same run (an icosphere of 1,280 faces): ratios against it.

Usage: .venv/bin/python benchmarks/bench_viewer.py [--repeats 7] [--frames 120] [--mesh PATH]
(default mesh: ../shared/data/models/happy_buddha_vhacd_monk.off, or MESHSTUDY_SHARED_DATA/models/...).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import threading
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("MESHSTUDY_SHARED_DATA", REPO.parent / "shared" / "data"))
DEFAULT_MESH = SHARED_DATA / "models" / "happy_buddha_vhacd_monk.off"
CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
TARGET_SECONDS = 1.0


class _Handler(SimpleHTTPRequestHandler):
    roots: ClassVar[dict[str, Path]] = {}
    extensions_map: ClassVar[dict[str, str]] = {  # type: ignore[misc]
        **SimpleHTTPRequestHandler.extensions_map, ".js": "text/javascript", ".glb": "model/gltf-binary"}

    def translate_path(self, path: str) -> str:
        path = path.split("?", 1)[0]
        for prefix, root in self.roots.items():
            if path.startswith(prefix):
                target = (root / path[len(prefix):]).resolve()
                if root.resolve() in target.parents:
                    return str(target)
        return "/nonexistent"

    def log_message(self, format: str, *args: Any) -> None:
        pass


def make_pairs(mesh_path: Path, out: Path) -> dict[str, int]:
    """Write buddha_ref/buddha_dist and small_ref/small_dist GLBs; returns face counts."""
    import trimesh

    from meshstudy.geometry.gltf import to_glb
    from meshstudy.geometry.io import load_mesh
    from meshstudy.geometry.normals import vertex_normals

    mesh = load_mesh(mesh_path)
    v, f = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
    rng = np.random.default_rng(2009)
    diag = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    noisy = v + vertex_normals(v, f) * rng.normal(0.0, 0.001 * diag, size=(len(v), 1))
    (out / "buddha_ref.glb").write_bytes(to_glb(v, f))
    (out / "buddha_dist.glb").write_bytes(to_glb(noisy, f))
    sphere = trimesh.creation.icosphere(subdivisions=3)
    sv, sf = np.asarray(sphere.vertices, np.float64), np.asarray(sphere.faces, np.int64)
    (out / "small_ref.glb").write_bytes(to_glb(sv, sf))
    (out / "small_dist.glb").write_bytes(to_glb(sv * 1.01, sf))
    return {"buddha": len(f), "small": len(sf)}


MEASURE_LOAD = """async ([left, right]) => {
    const gl = harness.viewer.renderer.getContext();
    const px = new Uint8Array(4);
    const t0 = performance.now();
    await harness.viewer.show({left, right}, {referenceSide: 'left'});
    gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
    const t1 = performance.now();
    const fetches = performance.getEntriesByType('resource').filter(e => e.name === left || e.name === right);
    const fetchEnd = Math.max(...fetches.map(e => e.responseEnd));
    return {total: t1 - t0, fetch: fetchEnd - t0};
}"""

MEASURE_FRAMES = """async (frames) => {
    const v = harness.viewer;
    const gl = v.renderer.getContext();
    const px = new Uint8Array(4);
    const cpu = [];
    for (let i = 0; i < frames; i++) {
        const t0 = performance.now();
        v.controls.rotateLeft(0.02);
        v.render();
        gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
        cpu.push(performance.now() - t0);
    }
    const paced = await new Promise((resolve) => {
        const stamps = [];
        const step = (t) => {
            stamps.push(t);
            if (stamps.length > frames) { resolve(stamps.slice(1).map((s, i) => s - stamps[i])); return; }
            v.controls.rotateLeft(0.02);  // 'change' -> render at this animation frame
            requestAnimationFrame(step);
        };
        requestAnimationFrame(step);
    });
    return {cpu, paced};
}"""


def median(xs: list[float]) -> float:
    return float(statistics.median(xs))


def p95(xs: list[float]) -> float:
    return float(np.percentile(xs, 95))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--mesh", type=Path, default=DEFAULT_MESH)
    args = parser.parse_args()
    if not args.mesh.is_file():
        print(f"bench_viewer: mesh not found: {args.mesh} (set MESHSTUDY_SHARED_DATA or pass --mesh); nothing measured")
        return 1
    if not Path(CHROMIUM).is_file():
        print(f"bench_viewer: {CHROMIUM} not found (apt-get install -y chromium); nothing measured")
        return 1
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as tmp:
        faces = make_pairs(args.mesh, Path(tmp))
        sizes = {p.stem: p.stat().st_size for p in Path(tmp).glob("*.glb")}
        handler = type("H", (_Handler,), {"roots": {"/web/": REPO / "web", "/tests/web/": REPO / "tests" / "web",
                                                     "/glb/": Path(tmp)}})
        server = ThreadingHTTPServer(("127.0.0.1", 0), handler)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        base = f"http://127.0.0.1:{server.server_address[1]}"
        results: dict[str, dict[str, list[float]]] = {}
        try:
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
                page = browser.new_page(viewport={"width": 1280, "height": 1024})
                page.goto(f"{base}/tests/web/harness.html")
                page.wait_for_function("document.body.dataset.ready === '1'")
                for name in ("small", "buddha"):  # warm-up: shader compilation, JIT
                    page.evaluate(MEASURE_LOAD, [f"{base}/glb/{name}_ref.glb?w", f"{base}/glb/{name}_dist.glb?w"])
                for r in range(args.repeats):
                    for name in ("small", "buddha"):  # interleaved, so both see the same machine load
                        urls = [f"{base}/glb/{name}_ref.glb?r={r}", f"{base}/glb/{name}_dist.glb?r={r}"]
                        res = page.evaluate(MEASURE_LOAD, urls)
                        d = results.setdefault(name, {"load": [], "fetch": [], "cpu": [], "paced": []})
                        d["load"].append(res["total"])
                        d["fetch"].append(res["fetch"])
                for name in ("small", "buddha"):
                    page.evaluate(MEASURE_LOAD, [f"{base}/glb/{name}_ref.glb?f", f"{base}/glb/{name}_dist.glb?f"])
                    frames = page.evaluate(MEASURE_FRAMES, args.frames)
                    results[name]["cpu"] = frames["cpu"]
                    results[name]["paced"] = frames["paced"]
                browser.close()
        finally:
            server.shutdown()
            server.server_close()

    b, s = results["buddha"], results["small"]
    print(f"bench_viewer: headless Chromium + SwiftShader, 1280x1024, {args.repeats} repeats, {args.frames} frames, "
          f"{os.cpu_count()} CPUs")
    print(f"  pair: {args.mesh.name} ({faces['buddha']:,} faces, GLBs {sizes['buddha_ref'] / 1e6:.2f} + "
          f"{sizes['buddha_dist'] / 1e6:.2f} MB); baseline: icosphere ({faces['small']:,} faces)")
    print(f"  {'':34s}{'buddha':>12s}{'baseline':>12s}{'ratio':>9s}")
    rows = [
        ("start -> both drawn, median (ms)", median(b["load"]), median(s["load"])),
        ("  of which both GLBs fetched (ms)", median(b["fetch"]), median(s["fetch"])),
        ("start -> both drawn, max (ms)", max(b["load"]), max(s["load"])),
        ("frame while rotating, median (ms)", median(b["cpu"]), median(s["cpu"])),
        ("frame while rotating, p95 (ms)", p95(b["cpu"]), p95(s["cpu"])),
        ("rAF interval while rotating (ms)", median(b["paced"]), median(s["paced"])),
    ]
    for label, x, y in rows:
        print(f"  {label:34s}{x:12.1f}{y:12.1f}{x / y if y else float('nan'):9.2f}")
    verdict = "meets" if median(b["load"]) < TARGET_SECONDS * 1000 else "MISSES"
    print(f"  target: both drawn in < {TARGET_SECONDS:.0f} s: {verdict} it "
          f"({median(b['load']) / 1000:.2f} s median, {max(b['load']) / 1000:.2f} s worst)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
