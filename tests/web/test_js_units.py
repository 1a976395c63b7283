"""The page's pure modules (outbox, interaction recorder, markdown, rendering, api client, GLB cache) under
node's built-in test runner: tests/web/js/*.test.mjs."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

JS_TESTS = Path(__file__).resolve().parent / "js"


@pytest.mark.parametrize("script", sorted(p.name for p in JS_TESTS.glob("*.test.mjs")))
def test_node_unit_tests(script: str) -> None:
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed (TOOLCHAIN.md: node 20 + npm)")
    result = subprocess.run([node, "--test", "--test-reporter=tap", str(JS_TESTS / script)],
                            capture_output=True, text=True, timeout=60, check=False)
    failed = [line for line in result.stdout.splitlines() if line.startswith("not ok")]
    assert result.returncode == 0, f"{script}: {failed or result.stderr[-2000:]}\n{result.stdout[-4000:]}"
