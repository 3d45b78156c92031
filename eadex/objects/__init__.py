"""Built-in articulated objects: ``get(name)`` and ``names()`` (filled in by ``eadex.objects.builtin``)."""

from __future__ import annotations

from eadex.objects.config import PARTS, ObjectConfig

__all__ = ["ObjectConfig", "PARTS", "get", "names"]


def names() -> tuple[str, ...]:
    """Names of the built-in objects."""
    from eadex.objects import builtin

    return builtin.names()


def get(name: str) -> ObjectConfig:
    """The :class:`ObjectConfig` of a built-in object (assets must exist under ``assets/objects``)."""
    from eadex.objects import builtin

    return builtin.get(name)
