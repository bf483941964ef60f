"""Name -> plugin registries (dict lookups; unknown names list the valid ones)."""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping
from typing import Any, Generic, TypeVar

from app.core.errors import ConfigError, UnknownNameError

T = TypeVar("T")


class Registry(Generic[T]):
    """A dict of named plugins of one kind ("driver", "world", "resolver", ...)."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._items: dict[str, T] = {}

    def register(self, name: str, item: T) -> T:
        """Add ``item`` under ``name``; a second plugin with the same name is a programming error."""
        if name in self._items:
            raise ConfigError(f"{self.kind} {name!r} is registered twice")
        self._items[name] = item
        return item

    def get(self, name: str) -> T:
        """Return the plugin called ``name`` or raise :class:`UnknownNameError` listing the valid names."""
        try:
            return self._items[name]
        except KeyError:
            raise UnknownNameError(self.kind, name, self._items) from None

    def names(self) -> list[str]:
        """Registered names in registration order."""
        return list(self._items)

    def __contains__(self, name: object) -> bool:
        return name in self._items

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)


def import_plugin(kind: str, modules: Mapping[str, str], name: str) -> Any:
    """``PLUGIN`` of the module registered as ``name`` in ``modules`` (name -> module path), imported on first use;
    UnknownNameError lists the valid names. Lazy, so a plugin's heavy imports cost only the sessions that use it."""
    if name not in modules:
        raise UnknownNameError(kind, name, modules)
    return importlib.import_module(modules[name]).PLUGIN
