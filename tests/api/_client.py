"""Starlette's TestClient, imported without its warning that it will move from httpx to httpx2 (it works)."""

import warnings

warnings.filterwarnings("ignore", message="Using `httpx` with `starlette.testclient` is deprecated")

from fastapi.testclient import TestClient  # noqa: E402

__all__ = ["TestClient"]
