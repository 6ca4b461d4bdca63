"""Exceptions raised for bad user input."""

from __future__ import annotations

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad user input: a value, a file, a key.

    The message is one line that says what is wrong and where (file, key, value).
    The command line prints it alone and exits with status 2; library callers can
    catch it as a ``ValueError``.
    """
