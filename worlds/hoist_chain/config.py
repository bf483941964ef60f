"""Settings of the hoist chain world (``--hoist-chain-*``): the chain, its links and the success tolerances."""

from __future__ import annotations

from dataclasses import dataclass, field

from app.core.errors import ConfigError
from app.core.settings import Settings, setting

CHAIN_MODEL_NAMES = ("collision", "simple")  # the keys of worlds.hoist_chain.models.CHAIN_MODELS


@dataclass(frozen=True)
class LinkGeometry(Settings):
    """Outer length and width of one link and its bar diameter [m]."""

    length_m: float = setting(0.50, "--hoist-chain-link-length", "outer link length", unit="m", gt=0, le=2,
                              aliases=("--link-length",))
    width_m: float = setting(0.26, "--hoist-chain-link-width", "outer link width", unit="m", gt=0, le=2,
                             aliases=("--link-width",))
    bar_diameter_m: float = setting(0.06, "--hoist-chain-link-bar", "link bar diameter", unit="m", gt=0, le=0.5,
                                    aliases=("--link-bar",))

    def __post_init__(self) -> None:
        super().__post_init__()
        d, w, length = self.bar_diameter_m, self.width_m, self.length_m
        if not (w - 2 * d >= 1.5 * d and length - 2 * d >= w - 2 * d):
            raise ConfigError(f"chain link {length:g} x {w:g} m with {d:g} m bars (--hoist-chain-link-*): the opening "
                              "(width - 2 bars) must be at least 1.5 bar diameters and no wider than it is long")

    @property
    def radius_m(self) -> float:
        return self.bar_diameter_m / 2.0

    @property
    def pitch_m(self) -> float:
        """Centre distance of two links hanging taut [m]."""
        return self.length_m - 2.0 * self.bar_diameter_m

    @property
    def side_offset_m(self) -> float:
        """Distance of a side bar's centreline from the link axis [m]."""
        return self.width_m / 2.0 - self.radius_m

    @property
    def end_offset_m(self) -> float:
        """Height of the end bars' centrelines above/below the link centre [m]."""
        return self.length_m / 2.0 - self.radius_m


@dataclass(frozen=True)
class ChainConfig(Settings):
    """Hoist chain world settings (SI units).

    Attributes:
        model: "collision" or "simple" (see worlds/hoist_chain/chain.py).
        mass_kg: whole chain [kg] (the seed's lower hoist chains weigh 680 kg).
        links: number of links.
        link: link geometry (outer length, width, bar diameter [m]).
        slot_clearance_m: clearance each side of the link's bar in the clevis slot [m].
        seat_depth_m: how deep the seated link's lowest point is below the plates' top [m].
        crane_stiffness_n_m: the hoist's centring spring [N/m] around the seated height.
        swivel_friction_nm: Coulomb friction of the hook swivel [N m].
        substeps: Bullet sub-steps per physics step (0: none).
        solver_iterations: Bullet constraint solver iterations per (sub-)step (PyBullet's default is 50).
        rotation_tol_deg, min_depth_m, settle_s: success tolerances (module docstring of the world).
    """

    TITLE = "hoist_chain world"
    model: str = setting("collision", "--hoist-chain", "chain model: interlocked rigid links with self-collision "
                         "(collision) or links on two revolute axes each (simple)", choices=CHAIN_MODEL_NAMES,
                         aliases=("--chain",))
    mass_kg: float = setting(680.0, "--hoist-chain-mass", "whole chain mass (680: the seed's lower hoist chain)",
                             unit="kg", gt=0, le=10_000, aliases=("--chain-mass",))
    links: int = setting(7, "--hoist-chain-links", "links", ge=2, le=30, aliases=("--chain-links",))
    link: LinkGeometry = field(default_factory=LinkGeometry)
    slot_clearance_m: float = setting(0.02, help="clearance each side of the bar in the slot", unit="m", gt=0, le=0.5)
    seat_depth_m: float = setting(0.10, help="seated link's lowest point below the plates' top", unit="m", gt=0, le=1)
    crane_stiffness_n_m: float = setting(1000.0, help="hoist centring spring", unit="N/m", gt=0, le=1e7)
    swivel_friction_nm: float = setting(10.0, help="hook swivel Coulomb friction", unit="N m", ge=0, le=1e5)
    substeps: int = setting(0, "--hoist-chain-substeps", "Bullet sub-steps per physics step in this world", ge=0,
                            le=100, aliases=("--chain-substeps",))
    solver_iterations: int = setting(20, help="Bullet solver iterations per (sub-)step", ge=1, le=1000)
    rotation_tol_deg: float = setting(10.0, help="rotation tolerance of success", unit="deg", gt=0, le=180)
    min_depth_m: float = setting(0.05, help="seating depth of success", unit="m", gt=0, le=1)
    settle_s: float = setting(0.5, help="time untouched after release for success", unit="s", ge=0, le=60)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.min_depth_m < self.seat_depth_m < self.link.length_m / 3:
            raise ConfigError(f"need min_depth_m ({self.min_depth_m:g}) < seat_depth_m ({self.seat_depth_m:g}) "
                              f"< a third of --hoist-chain-link-length ({self.link.length_m / 3:.3f}) [m]")
