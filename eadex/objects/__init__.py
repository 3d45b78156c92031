"""Built-in articulated objects: ``get(name)`` and ``names()`` (filled in by ``eadex.objects.builtin``)."""

from __future__ import annotations

from eadex.objects.config import PARTS, ObjectConfig

__all__ = ["ObjectConfig", "PARTS", "get", "names"]


def names() -> tuple[str, ...]:
    """Names of the built-in objects."""
    from eadex.objects import builtin

    return builtin.names()


def get(name: str) -> ObjectConfig:
    """The :class:`ObjectConfig` of a built-in object, or of an asset folder made by
    ``eadex assets import-object`` when ``name`` is such a folder's path (e.g. imported ARCTIC objects)."""
    from pathlib import Path

    from eadex.objects import builtin

    if ("/" in name or name.startswith(".")) and Path(name).is_dir():
        from eadex.objects.importer import load_object

        return load_object(name)
    return builtin.get(name)
