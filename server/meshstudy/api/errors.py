"""One place that turns domain errors into HTTP responses: ``{"detail": "<what is wrong and how to fix it>"}``."""

from __future__ import annotations

from fastapi import FastAPI, Request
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


def install(app: FastAPI) -> None:
    app.add_exception_handler(MeshstudyError, _handle)
