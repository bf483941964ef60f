"""Name -> plugin registries: dict lookups whose entries may be lazy ``"module:attr"`` references.

A lazy entry is imported the first time :meth:`Registry.get` asks for it, so listing the names (``--help``, an
error that lists the valid choices) imports no plugin, and a plugin's heavy imports cost only the sessions that
use it. One mechanism serves every family: drivers, worlds, resolvers, actuators, controllers, benchmarks and
subcommands. An entry may also name its settings class (``config=``), found without importing the plugin.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from app.core.errors import ConfigError, UnknownNameError

T = TypeVar("T")


def load(ref: str) -> Any:
    """The object a ``"package.module:attr.sub"`` reference names (imports the module)."""
    module, sep, attr = ref.partition(":")
    if not sep or not module or not attr:
        raise ConfigError(f"plugin reference {ref!r} must look like 'package.module:attribute'")
    obj: Any = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


@dataclass(frozen=True)
class _Entry:
    """One registered plugin: the object itself, or a lazy reference (with arguments bound to it), and the
    settings class (or a reference to it)."""

    item: Any = None
    ref: str = ""
    args: tuple[Any, ...] = ()
    config: str | type | None = None


class Registry(Generic[T]):
    """Named plugins of one kind ("driver", "world", "resolver", ...); see the module docstring.

    Args:
        kind: what the plugins are, for messages ("unknown driver 'x'; choose one of: ...").
        entries: name -> ``"module:attr"`` references registered lazily, in order.
        config_attr: the attribute where this family's plugin objects keep their settings class
            (``DriverPlugin.config_class``), for entries registered without ``config``; "" for none.
    """

    def __init__(self, kind: str, entries: Mapping[str, str] | None = None, config_attr: str = "") -> None:
        self.kind, self.config_attr = kind, config_attr
        self._entries: dict[str, _Entry] = {}
        for name, ref in (entries or {}).items():
            self.register(name, ref)

    def register(self, name: str, item: T | str, *args: Any, config: type | str | None = None) -> T | str:
        """Add ``item`` under ``name``: an object, or a ``"module:attr"`` string imported on first use (called
        with ``args`` first when given: ``register("seed-norm", "m:SeedResolver", "norm")``). ``config`` is the
        entry's settings class or a reference to it. A second plugin with the same name is a programming error."""
        if name in self._entries:
            raise ConfigError(f"{self.kind} {name!r} is registered twice")
        if isinstance(item, str):
            self._entries[name] = _Entry(ref=item, args=args, config=config)
        elif args:
            raise ConfigError(f"{self.kind} {name!r}: bound arguments need a 'module:attr' reference")
        else:
            self._entries[name] = _Entry(item=item, config=config)
        return item

    def _entry(self, name: str) -> _Entry:
        try:
            return self._entries[name]
        except KeyError:
            raise UnknownNameError(self.kind, name, self._entries) from None

    def require(self, name: str) -> None:
        """Check that ``name`` is registered (imports nothing); :class:`UnknownNameError` lists the valid names."""
        self._entry(name)

    def get(self, name: str) -> T:
        """The plugin called ``name`` (imported now if lazy); :class:`UnknownNameError` lists the valid names."""
        entry = self._entry(name)
        if not entry.ref:
            return entry.item
        obj = load(entry.ref)
        return functools.partial(obj, *entry.args) if entry.args else obj

    def config_class(self, name: str) -> type | None:
        """The settings class of ``name``: the one registered with the entry (imports only that class's module),
        else the plugin's ``config_attr`` attribute (imports the plugin), else None (the plugin has none)."""
        entry = self._entry(name)
        if entry.config is not None:
            return load(entry.config) if isinstance(entry.config, str) else entry.config
        return getattr(self.get(name), self.config_attr) if self.config_attr else None

    def names(self) -> list[str]:
        """Registered names in registration order (imports nothing)."""
        return list(self._entries)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)
