"""The pair viewer alone (tests/web/harness.html), in real headless Chromium: drawing, one camera, disposal."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from PIL import Image
from playwright.sync_api import Page

pytestmark = pytest.mark.browser


def shot(page: Page) -> np.ndarray:
    """The page as an (h, w, 3) uint8 array."""
    return np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB"))


def lit_fraction(img: np.ndarray, background: tuple[int, int, int] = (0, 0, 0)) -> float:
    """Fraction of pixels that differ from the background by more than a few levels."""
    diff = np.abs(img.astype(np.int16) - np.array(background, np.int16)).max(axis=2)
    return float((diff > 12).mean())


def halves(img: np.ndarray, gap: int = 8) -> tuple[np.ndarray, np.ndarray]:
    w = img.shape[1]
    half = (w - gap) // 2
    return img[:, :half], img[:, w - half:]


def open_harness(page: Page, base: str, left: str, right: str | None, rendering: str = "{}") -> None:
    from urllib.parse import quote

    page.goto(f"{base}/tests/web/harness.html?rendering={quote(rendering)}")
    page.wait_for_function("document.body.dataset.ready === '1'")
    r = "null" if right is None else f"'{base}/glb/{right}.glb'"
    assert page.evaluate(f"harness.show('{base}/glb/{left}.glb', {r})") is True
    page.wait_for_function("document.getElementById('stage').dataset.rendered !== ''")


def test_both_meshes_drawn_in_their_halves(page: Page, static_server: str) -> None:
    page.set_viewport_size({"width": 1280, "height": 1024})
    open_harness(page, static_server, "sphere", "bumpy")
    left, right = halves(shot(page))
    assert lit_fraction(left) > 0.05, "nothing drawn in the left view"
    assert lit_fraction(right) > 0.05, "nothing drawn in the right view"
    frames = page.get_attribute("#stage", "data-frame")
    page.wait_for_timeout(400)
    assert page.get_attribute("#stage", "data-frame") == frames, "renders on demand only, not in a loop"


def same_image(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal up to rasterisation noise: SwiftShader's antialiasing at a different viewport offset changes a
    handful of edge pixels by one level."""
    d = np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=2)
    return int(d.max()) <= 3 and float((d > 0).mean()) < 1e-3


def drag(page: Page, x0: float, y0: float, dx: float, dy: float) -> None:
    """A left-button drag, then wait for the frame it causes."""
    before = int(page.get_attribute("#stage", "data-frame") or 0)
    page.mouse.move(x0, y0)
    page.mouse.down()
    for i in range(1, 9):
        page.mouse.move(x0 + dx * i / 8, y0 + dy * i / 8)
    page.mouse.up()
    page.wait_for_function(f"Number(document.getElementById('stage').dataset.frame) > {before}")
    page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


def test_a_drag_on_either_view_moves_both_identically(page: Page, static_server: str) -> None:
    page.set_viewport_size({"width": 1280, "height": 800})
    open_harness(page, static_server, "torus", "torus")
    l0, r0 = halves(shot(page))
    assert same_image(l0, r0), "the same mesh must start identically framed in both views"
    drag(page, 300, 400, 160, 60)  # on the left view
    l1, r1 = halves(shot(page))
    assert np.abs(l1.astype(int) - l0).max() > 50, "dragging did not rotate the left view"
    assert same_image(l1, r1), "a drag on the left view must move the right view identically"
    drag(page, 960, 400, -40, 120)  # on the right view
    l2, r2 = halves(shot(page))
    assert np.abs(l2.astype(int) - l1).max() > 50, "dragging the right view did not rotate the left one"
    assert same_image(l2, r2)
    summary = page.evaluate("harness.summary()")
    assert summary["rotations"] == 2
    assert summary["rotation_extent_deg"] > 10
    assert summary["time_to_first_interaction_ms"] is not None
    assert len(summary["camera_samples"]) >= 3 and all(len(s) == 8 for s in summary["camera_samples"])


def test_initial_view_frames_the_bounding_sphere_and_pan_is_off(page: Page, static_server: str) -> None:
    page.set_viewport_size({"width": 1366, "height": 768})
    open_harness(page, static_server, "torus", "torus")
    state = page.evaluate("""(() => { const v = harness.viewer; const s = v.cameraState();
        return {...s, radius: v.radius, center: v.center.toArray(), fov: v.camera.fov, aspect: v.camera.aspect,
                pan: v.controls.enablePan}; })()""")
    d = np.linalg.norm(np.subtract(state["position"], state["target"]))
    assert d == pytest.approx(2.5 * state["radius"], rel=1e-6)  # the paper default: 2.5 radii
    assert np.allclose(state["target"], state["center"])
    half_v = np.radians(state["fov"]) / 2
    half_h = np.arctan(np.tan(half_v) * state["aspect"])
    # the sphere touches the narrower side of the view: it is framed, not cut
    assert min(half_v, half_h) == pytest.approx(np.arcsin(1 / 2.5), rel=1e-6)
    assert state["pan"] is False
    page.mouse.move(600, 400)
    page.mouse.down(button="right")
    page.mouse.move(700, 450)
    page.mouse.up(button="right")
    assert np.allclose(page.evaluate("harness.viewer.cameraState().target"), state["target"])


def test_zoom_stays_within_the_configured_limits(page: Page, static_server: str) -> None:
    page.set_viewport_size({"width": 1280, "height": 800})
    open_harness(page, static_server, "sphere", "bumpy", '{"zoom": {"min_distance": 1.5, "max_distance": 4}}')
    distance = """(() => { const s = harness.viewer.cameraState();
        return Math.hypot(...s.position.map((p, i) => p - s.target[i])) / harness.viewer.radius; })()"""
    page.mouse.move(640, 400)
    for _ in range(6):
        page.mouse.wheel(0, -3000)
    page.wait_for_timeout(50)
    assert page.evaluate(distance) == pytest.approx(1.5, rel=1e-3)
    for _ in range(8):
        page.mouse.wheel(0, 3000)
    page.wait_for_timeout(50)
    assert page.evaluate(distance) == pytest.approx(4.0, rel=1e-3)
    summary = page.evaluate("harness.summary()")
    assert summary["zooms"] >= 1 and summary["zoom_extent"] > 0.9  # ln(2.5/1.5) + ln(4/1.5)


def test_keyboard_rotates_and_zooms_the_focused_view(page: Page, static_server: str) -> None:
    page.set_viewport_size({"width": 1280, "height": 800})
    open_harness(page, static_server, "torus", "torus")
    q0 = page.evaluate("harness.viewer.cameraState().quaternion")
    page.focus("canvas")
    page.keyboard.press("ArrowLeft")
    page.keyboard.press("ArrowUp")
    page.keyboard.press("+")
    q1 = page.evaluate("harness.viewer.cameraState().quaternion")
    assert not np.allclose(q0, q1)
    summary = page.evaluate("harness.summary()")
    assert summary["rotations"] >= 2 and summary["zooms"] == 1


def test_paper_rendering_by_default_and_config_rendering_otherwise(page: Page, static_server: str) -> None:
    page.set_viewport_size({"width": 1280, "height": 800})
    open_harness(page, static_server, "sphere", "sphere")
    info = page.evaluate("""(() => { const m = harness.viewer.meshes[0]; const s = harness.viewer.scenes.left;
        const lights = [];
        s.traverse(o => { if (o.isLight) lights.push({type: o.type, color: o.color.getHexString()}); });
        return {material: m.material.type, flat: m.material.flatShading, color: m.material.color.getHexString(),
                textured: !!m.material.map, normals: !!m.geometry.getAttribute('normal'), lights}; })()""")
    assert info["material"] == "MeshPhongMaterial" and info["flat"] is False and not info["textured"]
    assert info["normals"], "the exported normals must reach the viewer (smooth shading)"
    assert info["lights"] == [{"type": "PointLight", "color": "ffffff"}]
    img = shot(page)
    assert tuple(img[5, 5]) == (0, 0, 0), "the paper's background is black"
    centre = img[400, 320].astype(int)
    assert centre[0] == centre[1] == centre[2] and centre[0] > 60, "grey material, lit"

    custom = {"background": "#203040", "material": {"color": "#ff0000", "specular": "#000000"},
              "light": {"type": "directional"}}
    open_harness(page, static_server, "sphere", "sphere", json.dumps(custom))
    img = shot(page)
    assert tuple(img[5, 5]) == (0x20, 0x30, 0x40)
    r, g, b = img[400, 320].astype(int)
    assert r > 60 and g < 30 and b < 30


def test_geometries_and_materials_are_disposed_between_pairs(page: Page, static_server: str) -> None:
    page.set_viewport_size({"width": 1000, "height": 700})
    open_harness(page, static_server, "sphere", "bumpy")
    for left, right in [("torus", "torus"), ("bumpy", "sphere"), ("torus", "bumpy"), ("sphere", "sphere")]:
        page.evaluate(f"harness.show('{static_server}/glb/{left}.glb', '{static_server}/glb/{right}.glb')")
    memory = page.evaluate("harness.memory()")
    assert memory["geometries"] == 2, f"geometries leak between pairs: {memory}"
    programs = page.evaluate("harness.viewer.renderer.info.programs.length")
    assert programs <= 2


def test_one_mesh_alone_fills_the_canvas(page: Page, static_server: str) -> None:
    page.set_viewport_size({"width": 1280, "height": 800})
    open_harness(page, static_server, "sphere", None)
    img = shot(page)
    assert lit_fraction(img[:, 560:720]) > 0.5, "a single mesh is drawn in the middle of the canvas"


def test_a_missing_glb_is_an_error_naming_the_file(page: Page, static_server: str) -> None:
    page.goto(f"{static_server}/tests/web/harness.html")
    page.wait_for_function("document.body.dataset.ready === '1'")
    message = page.evaluate(f"harness.show('{static_server}/glb/nope.glb', null).then(() => 'loaded', e => e.message)")
    assert "nope.glb" in message and "could not load" in message
