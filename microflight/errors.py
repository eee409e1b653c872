"""The toolkit's error base."""

from __future__ import annotations

__all__ = ["MicroflightError"]


class MicroflightError(ValueError):
    """Base of every error the toolkit raises on purpose.

    It derives from :class:`ValueError` so that code written against the earlier releases (which
    raised plain ``ValueError`` for bad input) keeps working. The ``microflight`` command turns
    exactly these errors into one line on stderr (exit status 2) and lets any other exception
    show as the bug it is.
    """
