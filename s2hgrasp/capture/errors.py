"""The one error type of the capture pipeline: input that cannot become a scene cloud.

Everything a user can get wrong about a capture (an unreadable or empty file, a cloud in the
wrong units, a scene without a table or without an object on it) raises ``InputError`` with a
one-line message that says what was found and what to do; the CLI prints that line and exits
non-zero.
"""

from __future__ import annotations

__all__ = ["InputError"]


class InputError(ValueError):
    """A capture that cannot be turned into a model input; the message is one line."""
