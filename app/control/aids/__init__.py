"""Twist-level operator aids by ``--aids`` name, in the order the loop runs them (docs/operator-aids.md).

``fixture`` (guidance along the world's hole axis) shapes the operator's twist first, ``proximity`` then slows
what approaches the world, and ``keepout`` last guarantees that the tool and the held object stay out of the
world's zones. Each factory takes the world's declarations (:class:`~app.core.aids.WorldAids`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from app.control.aids.base import AidChain, AidContext, AidResult, NearPoint, TwistAid
from app.control.aids.fixture import GuidanceFixture
from app.control.aids.keepout import KeepOutZones
from app.control.aids.proximity import ProximitySlowdown
from app.core.aids import WorldAids
from app.core.registry import Registry

AIDS: Registry[Callable[[WorldAids], TwistAid]] = Registry("aid")
AIDS.register("fixture", lambda world: GuidanceFixture(world.guide))
AIDS.register("proximity", lambda world: ProximitySlowdown(world.proximity))
AIDS.register("keepout", lambda world: KeepOutZones(world.keep_out))


def make_chain(world: WorldAids, enabled: Iterable[str] = ()) -> AidChain:
    """Every registered aid for ``world``, in order, with ``enabled`` switched on (UnknownNameError lists them)."""
    enabled = list(enabled)
    for name in enabled:
        AIDS.get(name)
    return AidChain([AIDS.get(name)(world) for name in AIDS], enabled)


__all__ = ["AIDS", "AidChain", "AidContext", "AidResult", "GuidanceFixture", "KeepOutZones", "NearPoint",
           "ProximitySlowdown", "TwistAid", "make_chain"]
