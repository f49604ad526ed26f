"""Registries: the names by which configs, the command line and the env find their parts.

One :class:`Registry` per kind of part: robots (:mod:`lsrc_env.robots`), scenarios
(:mod:`lsrc_env.scenarios`), planners (:mod:`lsrc_env.planning`) and reward terms
(:mod:`lsrc_env.env.reward`). A registry is a dict from name to part, in registration order;
registering the same part again (a notebook cell re-run, a module imported twice) is a no-op,
another part under a taken name an error, and an unknown name is named with the registered
ones.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["Registry", "same_definition"]


def same_definition(a: Any, b: Any) -> bool:
    """Whether ``a`` and ``b`` are the same class or function (by module and qualified name:
    a re-imported module defines new objects of the same definition)."""
    def key(x):
        return getattr(x, "__module__", None), getattr(x, "__qualname__", None)

    return key(a) == key(b) if key(a)[1] is not None else a == b


class Registry(dict):
    """Named parts of one kind (module docstring).

    Args:
        kind: what a part is called in messages (``"robot"``, ``"scenario"``).
    """

    def __init__(self, kind: str) -> None:
        super().__init__()
        self.kind = kind

    def add(self, name: str, part: Any,
            same: Callable[[Any, Any], bool] = same_definition) -> Any:
        """Register ``part`` under ``name`` and return it.

        Raises:
            ValueError: an empty name, or ``name`` taken by another part (``same`` decides).
        """
        if not isinstance(name, str) or not name:
            raise ValueError(f"a {self.kind}'s name must be a non-empty string, got {name!r}")
        old = self.get(name)
        if old is not None and not same(old, part):
            raise ValueError(f"a {self.kind} named {name!r} is already registered")
        self[name] = part
        return part

    def lookup(self, name: str) -> Any:
        """The part registered as ``name``.

        Raises:
            ValueError: an unknown name (the message lists the registered ones).
        """
        try:
            return self[name]
        except (KeyError, TypeError):
            raise ValueError(f"unknown {self.kind} {name!r}; allowed: "
                             f"{', '.join(self)}") from None

    def names(self) -> list[str]:
        """The registered names, in registration order."""
        return list(self)
