"""One place that turns domain errors into HTTP responses: ``{"detail": "<what is wrong and how to fix it>"}``."""

from __future__ import annotations

import json
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from meshstudy.errors import ConfigError, MeshstudyError
from meshstudy.services.errors import ConflictError, InvalidInputError, NotFoundError, UnauthorizedError

STATUS: tuple[tuple[type[MeshstudyError], int], ...] = (
    (NotFoundError, 404),
    (ConflictError, 409),
    (UnauthorizedError, 401),
    (InvalidInputError, 422),
    (ConfigError, 422),
)


def status_of(exc: MeshstudyError) -> int:
    for cls, code in STATUS:
        if isinstance(exc, cls):
            return code
    return 400


async def _handle(_request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, MeshstudyError)
    code = status_of(exc)
    headers = {"WWW-Authenticate": "Bearer"} if code == 401 else None
    return JSONResponse({"detail": str(exc)}, status_code=code, headers=headers)


def _safe(value: Any) -> Any:
    """``value`` if strict JSON can carry it (no NaN / infinity), else its repr."""
    try:
        json.dumps(value, allow_nan=False)
    except (TypeError, ValueError):
        return repr(value)
    return value


async def _validation(_request: Request, exc: Exception) -> JSONResponse:
    """FastAPI's 422 list, with inputs made JSON-safe (its own handler fails with a 500 on a NaN input)."""
    assert isinstance(exc, RequestValidationError)
    detail = [
        {"type": e.get("type"), "loc": list(e.get("loc", ())), "msg": e.get("msg"), "input": _safe(e.get("input"))}
        for e in exc.errors()
    ]
    return JSONResponse({"detail": detail}, status_code=422)


def install(app: FastAPI) -> None:
    app.add_exception_handler(MeshstudyError, _handle)
    app.add_exception_handler(RequestValidationError, _validation)
