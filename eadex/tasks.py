"""Task registry: one task per (hand, object), ``make(task_id, backend=...)``.

Every task is the same bimanual articulation task (see :mod:`eadex.task` for the action and
observation spaces) on another embodiment/object; ids are ``"{hand}-{object}"``.

Task: both hands follow the retargeted built-in demonstration for the object and open its lid.
Randomizations: see :class:`eadex.task.TaskConfig` (``random_start``, ``init_noise``; off by default).
Success: the object stays on the 0.2 × 0.2 × 0.1 m platform for the whole episode and the final
articulation angle exceeds 45°.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from eadex.task import TaskConfig

_TASKS: dict[str, tuple[str, str, Callable[[], TaskConfig]]] = {}

HANDS: tuple[str, ...] = ("allegro", "inspire", "xhand")
OBJECTS: tuple[str, ...] = ("box", "mixer", "waffleiron")


def register(task_id: str, hand: str, obj: str) -> Callable[[Callable[[], TaskConfig]], Callable[[], TaskConfig]]:
    """Decorator registering ``default_config() -> TaskConfig`` as task ``task_id``."""

    def deco(fn: Callable[[], TaskConfig]) -> Callable[[], TaskConfig]:
        if task_id in _TASKS:
            raise ValueError(f"task {task_id!r} registered twice")
        _TASKS[task_id] = (hand, obj, fn)
        return fn

    return deco


def _default_for(obj: str) -> Callable[[], TaskConfig]:
    def default_config() -> TaskConfig:
        """Default configuration of this task."""
        return TaskConfig()

    default_config.__name__ = f"default_config_{obj}"
    return default_config


for _h in HANDS:
    for _o in OBJECTS:
        register(f"{_h}-{_o}", _h, _o)(_default_for(_o))


def names() -> tuple[str, ...]:
    """Registered task ids."""
    return tuple(sorted(_TASKS))


def default_config(task_id: str) -> TaskConfig:
    """The default :class:`TaskConfig` of a task."""
    return _lookup(task_id)[2]()


def _lookup(task_id: str) -> tuple[str, str, Callable[[], TaskConfig]]:
    if task_id not in _TASKS:
        raise KeyError(f"unknown task {task_id!r}; known tasks: {list(names())}")
    return _TASKS[task_id]


def make(task_id: str, backend: str = "mujoco", **kwargs: Any) -> Any:
    """Build the :class:`~eadex.env.EaDexEnv` of a task (kwargs go to the env; ``config`` defaults
    to the task's ``default_config()``)."""
    from eadex.env import EaDexEnv

    hand, obj, cfg = _lookup(task_id)
    kwargs.setdefault("config", cfg())
    return EaDexEnv(backend=backend, hand=hand, object=obj, **kwargs)
