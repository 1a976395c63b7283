"""Exceptions that describe a user's mistake.

Anything raised as a :class:`MeshstudyError` is shown by the command line as one line on stderr (no
traceback) and by the HTTP layer as a 4xx with the same message. The message must say what is wrong and
how to fix it.
"""


class MeshstudyError(Exception):
    """Base class of every error caused by input the user can fix."""


class MeshFormatError(MeshstudyError, ValueError):
    """A mesh file cannot be read: unknown extension, garbage, truncated, bad indices."""


class NonConformingError(MeshstudyError, ValueError):
    """Two meshes that must share vertices and faces do not."""


class UnknownNameError(MeshstudyError, KeyError):
    """A metric, distortion or shape name that is not registered."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class ConfigError(MeshstudyError, ValueError):
    """A study config with a mistake: the message names the file, the field and what is expected."""
