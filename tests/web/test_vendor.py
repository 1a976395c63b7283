"""The vendored three.js is exactly the pinned npm release, complete, and nothing more than the page uses."""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import pytest

WEB = Path(__file__).resolve().parents[2] / "web"
VENDOR = WEB / "vendor" / "three"
IMPORT_RE = re.compile(r"""(?:import|export)\s[^'";]*?from\s*['"]([^'"]+)['"]|import\s*\(\s*['"]([^'"]+)['"]""", re.S)


def _package() -> dict:
    return json.loads((WEB / "package.json").read_text(encoding="utf-8"))


def _manifest() -> dict:
    return json.loads((VENDOR / "MANIFEST.json").read_text(encoding="utf-8"))


def _imports(path: Path) -> list[str]:
    return [a or b for a, b in IMPORT_RE.findall(path.read_text(encoding="utf-8"))]


def test_pinned_version_is_exact_and_matches_manifest() -> None:
    pinned = _package()["dependencies"]["three"]
    assert re.fullmatch(r"\d+\.\d+\.\d+", pinned), f"web/package.json must pin an exact version, got {pinned!r}"
    assert _manifest()["version"] == pinned


def test_revision_in_three_core_matches_pin() -> None:
    pinned = _package()["dependencies"]["three"]
    text = (VENDOR / "build" / "three.core.js").read_text(encoding="utf-8")
    match = re.search(r"const REVISION = '(\d+)(?:dev)?';", text)
    assert match, "three.core.js has no REVISION constant: is it really three.js?"
    assert pinned.split(".")[1] == match.group(1), f"vendored r{match.group(1)} but web/package.json pins {pinned}"


def test_vendored_files_are_the_listed_ones_with_recorded_hashes() -> None:
    listed = sorted(_package()["vendored"]["three"])
    recorded = _manifest()["sha256"]
    on_disk = sorted(str(p.relative_to(VENDOR)) for p in VENDOR.rglob("*") if p.is_file() and p.name != "MANIFEST.json")
    assert on_disk == listed == sorted(recorded), "run web/scripts/vendor-three.sh to refresh web/vendor/three"
    for rel, digest in recorded.items():
        actual = hashlib.sha256((VENDOR / rel).read_bytes()).hexdigest()
        assert actual == digest, f"web/vendor/three/{rel} was edited (sha256 differs from MANIFEST.json)"


def _resolve(spec: str, importer: Path) -> Path | None:
    if spec == "three":
        return VENDOR / "build" / "three.module.js"
    if spec.startswith("three/addons/"):
        return VENDOR / "examples" / "jsm" / spec.removeprefix("three/addons/")
    if spec.startswith("."):
        return (importer.parent / spec).resolve()
    return None


def test_every_import_resolves_to_a_vendored_or_page_file_and_every_vendored_file_is_used() -> None:
    """Walk the import graph from the page's modules: nothing missing, nothing vendored that is never loaded."""
    todo = sorted((WEB / "js").glob("*.js"))
    assert todo, "web/js has no modules"
    seen: set[Path] = set()
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        for spec in _imports(path):
            target = _resolve(spec, path)
            where = path.relative_to(WEB)
            assert target is not None, f"{where} imports {spec!r}: only 'three', 'three/addons/' or relative"
            assert target.is_file(), f"{path.relative_to(WEB)} imports {spec!r}, which is not in web/"
            todo.append(target)
    used = {str(p.relative_to(VENDOR)) for p in seen if VENDOR in p.parents}
    listed = set(_package()["vendored"]["three"]) - {"LICENSE"}
    assert used == listed, f"vendored but unused: {sorted(listed - used)}; used but not listed: {sorted(used - listed)}"


@pytest.mark.parametrize("page", ["study.html"])
def test_import_map_points_at_the_vendored_build(page: str) -> None:
    html = (WEB / page).read_text(encoding="utf-8")
    match = re.search(r'<script type="importmap">(.*?)</script>', html, re.S)
    assert match, f"web/{page} has no import map"
    imports = json.loads(match.group(1))["imports"]
    assert imports == {
        "three": "/web/vendor/three/build/three.module.js",
        "three/addons/": "/web/vendor/three/examples/jsm/",
    }
