"""Kinematic model of the arm (pinocchio) from its URDF: FK, geometric Jacobians, limits, home pose.

The resolver's arm is the serial chain of 1-DOF joints from the URDF root to ``tool_link``;
joints off that chain (the gripper fingers) are locked at zero in this model and are not
part of the resolver. Vectors over the chain are ordered root to tool, shape (n,).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from app.core.errors import ModelError

_ONE_DOF = ("JointModelR", "JointModelP")  # revolute (X/Y/Z/unaligned) and prismatic joints


@dataclass(frozen=True)
class Pose:
    """A tool pose in the world frame: position [m], shape (3,), and rotation matrix, shape (3, 3)."""

    position: np.ndarray
    rotation: np.ndarray

    def quaternion_xyzw(self) -> np.ndarray:
        """The rotation as a unit quaternion (x, y, z, w), shape (4,)."""
        return quaternion_xyzw(self.rotation)


def quaternion_xyzw(rotation: np.ndarray) -> np.ndarray:
    """The unit quaternion (x, y, z, w), shape (4,), of a rotation matrix (3, 3): Eigen's conversion, the same
    values as ``pin.Quaternion(rotation).coeffs()``, which leaks ~80 bytes a call (pinocchio 4.1 / eigenpy 3.13:
    half a megabyte per simulated minute of recorded telemetry)."""
    m = rotation.tolist()
    trace = m[0][0] + m[1][1] + m[2][2]
    if trace > 0.0:
        t = math.sqrt(trace + 1.0)
        w, t = 0.5 * t, 0.5 / t
        return np.array([(m[2][1] - m[1][2]) * t, (m[0][2] - m[2][0]) * t, (m[1][0] - m[0][1]) * t, w])
    i = 1 if m[1][1] > m[0][0] else 0
    if m[2][2] > m[i][i]:
        i = 2
    j, k = (i + 1) % 3, (i + 2) % 3
    t = math.sqrt(m[i][i] - m[j][j] - m[k][k] + 1.0)
    q = [0.0, 0.0, 0.0, 0.0]
    q[i], t = 0.5 * t, 0.5 / t
    q[3] = (m[k][j] - m[j][k]) * t
    q[j] = (m[j][i] + m[i][j]) * t
    q[k] = (m[k][i] + m[i][k]) * t
    return np.array(q)


def load_urdf(path: Path) -> pin.Model:
    """The pinocchio model of the URDF at ``path``; a missing, unreadable or malformed file is a one-line
    :class:`ModelError` naming ``--urdf`` and the parser's first complaint (urdfdom prints its reasons on the
    process's stderr, and pinocchio's ValueError says only "not a valid URDF model")."""
    if path.is_dir():
        raise ModelError(f"--urdf {path} is a folder; pass the arm's .urdf file")
    if not path.is_file():
        raise ModelError(f"--urdf {path} does not exist; pass an existing .urdf file")
    try:
        with path.open("rb") as fh:
            head = fh.read(1 << 20)
    except OSError as exc:
        raise ModelError(f"--urdf {path} cannot be read ({exc.strerror or exc}); pass a readable .urdf file") from None
    if b"<robot" not in head:
        raise ModelError(f"--urdf {path} is not a URDF (no <robot> element in its first megabyte); pass the arm's "
                         ".urdf file")
    failure: Exception | None = None
    with _native_stderr() as said:
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (ValueError, RuntimeError) as exc:
            failure = exc
    if failure is None:
        if said:  # the parser's warnings about a file it accepted
            sys.stderr.write("\n".join(said) + "\n")
        return model
    reasons = [line.split("Error:", 1)[1].strip() for line in said if "Error:" in line]
    why = reasons[0] if reasons else str(failure).strip() or type(failure).__name__
    raise ModelError(f"--urdf {path} is not a valid URDF: {why}; fix its XML or pass another file") from None


@contextlib.contextmanager
def _native_stderr() -> Iterator[list[str]]:
    """Capture what native code writes to file descriptor 2 into the yielded list (its lines, filled on exit)."""
    lines: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines.extend(tmp.read().decode("utf-8", "replace").splitlines())


class RobotModel:
    """The arm's chain from the URDF root to ``tool_link``.

    Attributes:
        joint_names: chain joint names, root to tool, length n.
        lower, upper: joint position limits [rad or m], shape (n,).
        velocity_limit: joint speed limits [rad/s or m/s], shape (n,).
        effort_limit: joint effort limits [N m or N], shape (n,).
        revolute: True where the chain joint is revolute, shape (n,).
        home: home pose [rad or m], shape (n,).
    """

    def __init__(self, urdf_path: str | Path, tool_link: str, home: np.ndarray | None = None) -> None:
        self.urdf_path = Path(urdf_path)
        self.tool_link = tool_link
        full = load_urdf(self.urdf_path)
        if not full.existFrame(tool_link):
            links = sorted({f.name for f in full.frames if f.type == pin.FrameType.BODY})
            raise ModelError(f"link {tool_link!r} is not in {self.urdf_path.name}; choose --tool-link from: "
                             + ", ".join(links))
        chain: list[int] = []
        jid = full.frames[full.getFrameId(tool_link)].parentJoint
        while jid > 0:
            chain.append(jid)
            jid = full.parents[jid]
        chain.reverse()
        for jid in chain:
            kind = full.joints[jid].shortname()
            if full.joints[jid].nq != 1 or not kind.startswith(_ONE_DOF):
                raise ModelError(f"joint {full.names[jid]!r} ({kind}) on the chain to {tool_link!r} is not a "
                                 "1-DOF revolute or prismatic joint; only those are supported")
        kinds = [full.joints[j].shortname() for j in chain]
        n_revolute = sum(k.startswith("JointModelR") for k in kinds)
        if n_revolute < 6:
            raise ModelError(f"the chain to {tool_link!r} has {n_revolute} revolute joints; an arm needs >= 6 "
                             "(choose another --tool-link or URDF)")
        locked = [j for j in range(1, full.njoints) if j not in chain]
        self.model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
        self.data = self.model.createData()
        self.full_model = full
        self.n = self.model.nq
        self.joint_names = [self.model.names[j] for j in range(1, self.model.njoints)]
        self.off_chain_joints = [full.names[j] for j in locked]
        self.revolute = np.array([k.startswith("JointModelR") for k in kinds])
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()
        self.velocity_limit = self.model.velocityLimit.copy()
        self.effort_limit = self.model.effortLimit.copy()
        if np.any(self.upper <= self.lower) or np.any(self.velocity_limit <= 0):
            raise ModelError(f"{self.urdf_path.name}: every chain joint needs lower < upper and velocity > 0 "
                             "in its <limit> tag")
        self.tool_frame = self.model.getFrameId(tool_link)
        self.home = self.default_home() if home is None else self.validate_q(home, "home pose")

    def default_home(self) -> np.ndarray:
        """The zero pose where it lies within every joint's limits, otherwise the middle of each range [rad]."""
        zero = np.zeros(self.n)
        if np.all((self.lower <= zero) & (zero <= self.upper)):
            return zero
        return 0.5 * (self.lower + self.upper)

    def validate_q(self, q: np.ndarray, what: str = "joint vector") -> np.ndarray:
        """Return ``q`` as a float array of shape (n,), or raise ModelError naming the bad entry."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,):
            raise ModelError(f"{what} needs {self.n} values ({', '.join(self.joint_names)}), got shape {q.shape}")
        bad = ~np.isfinite(q) | (q < self.lower - 1e-9) | (q > self.upper + 1e-9)
        if np.any(bad):
            i = int(np.argmax(bad))
            raise ModelError(f"{what}: {self.joint_names[i]} = {q[i]:.4f} is outside "
                             f"[{self.lower[i]:.4f}, {self.upper[i]:.4f}]")
        return q

    def fk(self, q: np.ndarray) -> Pose:
        """Tool pose in the world frame at joint vector ``q`` (n,) [rad]."""
        pin.framesForwardKinematics(self.model, self.data, q)
        m = self.data.oMf[self.tool_frame]
        return Pose(m.translation.copy(), m.rotation.copy())

    def jacobian(self, q: np.ndarray, frame: str = "world") -> np.ndarray:
        """Geometric Jacobian of the tool frame, shape (6, n): rows linear [m/s], then angular [rad/s].

        ``frame="world"`` gives the velocity of the tool origin in world axes; ``frame="tool"`` the same
        twist expressed in the tool frame's axes.
        """
        ref = {"world": pin.LOCAL_WORLD_ALIGNED, "tool": pin.LOCAL}.get(frame)
        if ref is None:
            raise ModelError(f"Jacobian frame must be 'world' or 'tool', got {frame!r}")
        return pin.computeFrameJacobian(self.model, self.data, q, self.tool_frame, ref)

    def pose_and_jacobian(self, q: np.ndarray) -> tuple[Pose, np.ndarray]:
        """Tool pose and world-frame Jacobian (6, n) in one pass (the loop's per-tick call)."""
        jac = pin.computeFrameJacobian(self.model, self.data, q, self.tool_frame, pin.LOCAL_WORLD_ALIGNED)
        m = self.data.oMf[self.tool_frame]
        return Pose(m.translation.copy(), m.rotation.copy()), jac

    def point_jacobian(self, q: np.ndarray, link: str, point: np.ndarray) -> np.ndarray:
        """Linear-velocity Jacobian (3, n) in world axes of the world ``point`` [m] (3,) carried by URDF link
        ``link`` at joint vector ``q`` (n,) [rad]; ModelError for a link the model does not have."""
        if not self.model.existFrame(link):
            raise ModelError(f"link {link!r} is not in {self.urdf_path.name}")
        frame = self.model.getFrameId(link)
        jac = pin.computeFrameJacobian(self.model, self.data, q, frame, pin.LOCAL_WORLD_ALIGNED)
        r = np.asarray(point, dtype=float) - self.data.oMf[frame].translation
        return jac[:3] - pin.skew(r) @ jac[3:]

    def random_q(self, rng: np.random.Generator, margin: float = 0.0) -> np.ndarray:
        """A uniformly random joint vector (n,) at least ``margin`` [rad] inside every limit."""
        return rng.uniform(self.lower + margin, self.upper - margin)


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """World-frame rotation vector [rad], shape (3,), that turns ``current`` (3, 3) into ``target`` (3, 3)."""
    return pin.log3(target @ current.T)
