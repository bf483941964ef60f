"""One-joint test rigs of Appendix B, each running k copies in parallel (one per load or gain setting).

Mechanics are integrated semi-implicitly at step dt: speed from the present actuator force, position
from the new speed, then the oil from the new speed (the order that keeps the stiff pressure state
stable). Controllers, when given, are sampled every ``1 / sample_hz`` with a zero-order hold on the
spool and see the true angle and the seed's difference-quotient speed (theta_k - theta_k-1) / T.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from app.actuation.controllers import ControlInput, JointController
from app.actuation.hydraulics.couplings import joint_range, linkage_stroke
from app.actuation.hydraulics.drives import Drives
from app.actuation.hydraulics.params import DriveSpec, _merge, drive_spec
from app.core.errors import ConfigError

GRAVITY_MPS2 = 9.81
RIG_KEYS = ("spool", "loads_kg", "duration_s", "mass_kg", "inertia_kg_m2", "friction_n_m")
FRICTION_SMOOTHING_RADPS = 1e-3  # [rad/s] Coulomb friction ramps over this speed (regularised sign)


@dataclass
class Trace:
    """Sampled run of k rigs: times (T,) [s]; joint q, qd, actuator stroke x, speed v, P_L, spool (T, k)."""

    t_s: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    x: np.ndarray
    v: np.ndarray
    pressure_pa: np.ndarray
    spool: np.ndarray


class JointRig:
    """k identical joints (or a lifted mass) driven by one valve-actuator each.

    Args:
        spec: the drive (a linear cylinder lifting a mass, a cylinder linkage, or a geared motor).
        model: hydraulic model name.
        k: number of parallel copies.
        inertia: joint inertia [kg m^2] or moved mass [kg], scalar or (k,).
        load: external joint effort opposing motion, f(q (k,)) -> (k,) [N m or N] (e.g. gravity).
        friction: constant (Coulomb) friction [N m or N].
    """

    def __init__(self, spec: DriveSpec, model: str, k: int, inertia: float | np.ndarray,
                 load: Callable[[np.ndarray], np.ndarray], friction: float = 0.0) -> None:
        if spec.linkage is not None:
            self.stops = joint_range(spec.linkage, spec.stroke_m)
        else:
            self.stops = (-np.inf, np.inf)
        self.spec, self.k = spec, k
        self.drives = Drives([spec] * k, model, np.full(k, self.stops[0]), np.full(k, self.stops[1]))
        self.inertia = np.broadcast_to(np.asarray(inertia, dtype=float), (k,))
        self.load, self.friction = load, friction

    def stroke(self, q: np.ndarray) -> np.ndarray:
        """Actuator coordinate (k,): cylinder stroke [m] of a linkage, else ratio * q."""
        lk = self.spec.linkage
        if lk is None:
            return self.spec.gear_ratio * q
        return linkage_stroke(lk.angle_at_zero_rad + lk.direction * q, lk.a_m, lk.b_m, lk.d_m)

    def run(self, q0: float | np.ndarray, duration_s: float, dt_s: float, spool: float | np.ndarray = 0.0,
            controller: JointController | None = None, target: float | np.ndarray = 0.0,
            sample_hz: float | None = None, samples: int = 1500, qd0: float | np.ndarray = 0.0) -> Trace:
        """Start at ``q0`` [rad or m] moving at ``qd0`` with the oil holding the load; step the spool to
        ``spool`` (or run ``controller`` towards ``target``); keep about ``samples`` rows of the trace."""
        k, drives = self.k, self.drives
        every = 1
        if controller is not None:
            every = max(1, round(1.0 / ((sample_hz or 1.0 / dt_s) * dt_s)))
            if abs(every * dt_s * (sample_hz or 1.0 / dt_s) - 1.0) > 1e-6:
                raise ConfigError(f"sample_hz {sample_hz} must divide the rig rate {1.0 / dt_s:.0f} Hz")
        n = round(duration_s / dt_s)
        keep = max(1, n // samples)
        q = np.broadcast_to(np.asarray(q0, dtype=float), (k,)).copy()
        qd = np.broadcast_to(np.asarray(qd0, dtype=float), (k,)).copy()
        drives.reset(q, self.load(q))
        effort = self.load(q)
        command = np.broadcast_to(np.asarray(spool, dtype=float), (k,)).copy()
        q_ref = np.broadcast_to(np.asarray(target, dtype=float), (k,))
        zero = np.zeros(k)
        q_last = q.copy()
        rows: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        if controller is not None:
            controller.reset()
        lagging = bool(np.any(drives.spool_tau > 0))
        lo, hi = self.stops
        stops = bool(np.isfinite(lo) or np.isfinite(hi))
        for i in range(n):
            if controller is not None and i % every == 0:
                period, q_now = every * dt_s, q.copy()
                inp = ControlInput(q=q_now, qd=(q_now - q_last) / period, q_ref=q_ref, qd_ref=zero, dt_s=period,
                                   to_spool=lambda v, at=q_now: drives.spool_for(v, zero, at),
                                   spool_sign=np.sign(drives.ratio))
                command = controller.update(inp)
                q_last = q_now
                drives.set_command(command, dt_s)
            elif i == 0 or lagging:  # the spool follows the held command through its lag, step by step
                drives.set_command(command, dt_s)
            if drives.kinematic:
                qd = drives.step(q, qd, dt_s)
                q = q + dt_s * qd
            else:
                drive = effort - self.load(q)
                if self.friction:
                    drive = drive - self.friction * np.clip(qd / FRICTION_SMOOTHING_RADPS, -1.0, 1.0)
                qd = qd + dt_s * drive / self.inertia
                q = q + dt_s * qd
            if stops and (q.min() < lo or q.max() > hi):  # inelastic end stops of the cylinder stroke
                at_stop = (q < lo) | (q > hi)
                q = np.clip(q, lo, hi)
                qd = np.where(at_stop, 0.0, qd)
            if not drives.kinematic:
                effort = drives.step(q, qd, dt_s)
            if i % keep == 0:
                rows.append(((i + 1) * dt_s, q, qd, drives.model.pressure.copy(), drives.spool.copy(),
                             drives.ratio.copy()))
        t = np.array([r[0] for r in rows])
        qs, qds = np.array([r[1] for r in rows]), np.array([r[2] for r in rows])
        return Trace(t_s=t, q=qs, qd=qds, x=np.array([self.stroke(r[1]) for r in rows]),
                     v=np.array([r[5] * r[2] for r in rows]), pressure_pa=np.array([r[3] for r in rows]),
                     spool=np.array([r[4] for r in rows]))


def lifted_mass(mass_kg: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """Gravity on masses (k,) [kg] lifted straight up: load [N] (k,), whatever the stroke."""
    weight = GRAVITY_MPS2 * np.asarray(mass_kg, dtype=float)
    return lambda q: weight


def mass_on_link(mass_kg: float, link_m: float) -> Callable[[np.ndarray], np.ndarray]:
    """Gravity torque m g b sin(theta) [N m] of a point mass on link b, opposing the cylinder (B.2.1)."""
    return lambda q: mass_kg * GRAVITY_MPS2 * link_m * np.sin(q)


def bench_spec(config: dict[str, Any], case: str) -> DriveSpec:
    """The drive of benchmark rig ``case`` ("b1", "b2", "b3"): its table under the ``[bench]`` fluid and supply."""
    bench = config["bench"]
    merged = _merge(config, {"fluid": bench["fluid"], "supply": bench["supply"], "valve": bench["valve"]})
    return drive_spec(case, bench[case], merged, where=f"bench.{case}", extra_keys=RIG_KEYS)
