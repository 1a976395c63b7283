"""Domain errors of the use cases; the HTTP layer maps each class to one status code in one handler."""

from __future__ import annotations

from meshstudy.errors import MeshstudyError


class NotFoundError(MeshstudyError):
    """An unknown (or not the caller's) study, session, trial or stimulus: 404."""


class ConflictError(MeshstudyError):
    """A request that contradicts what is stored (another payload under a used rating id): 409."""


class InvalidInputError(MeshstudyError, ValueError):
    """Well-formed but unacceptable input (a score outside the scale, an unknown question): 422."""


class UnauthorizedError(MeshstudyError):
    """Missing or wrong researcher token: 401."""
