"""The dissertation's redundancy resolver (section 4.4.1), generalised to n = j - 6 redundant joints.

Lock every subset of n joints (C(j, n) candidates; the dissertation's count (m+n)^n overstates it),
solve the square 6x6 system of the other joints for the commanded twist, reinsert zeros for the locked
joints, and command the candidate a :class:`~app.control.resolvers.criteria.SelectionCriterion` prefers (the
dissertation's: the smallest largest joint change, "steering around singularities"). Its pseudo code
starts ``tempmax`` at 0 and never stores the winning index; this implements what its text describes.

All candidates from one LU: for one well-conditioned candidate B with locked joints S_B, factor the
j x j matrix A = [J; E^T] (E's columns pick the joints in S_B; det A = +-det J_B) with Eigen's
partial-pivot LU (via eigenpy, which pinocchio already depends on) and solve A X = [[0, dx], [-I, 0]].
That gives a particular solution x0 (zero at S_B) and a null-space basis N (j, n) of J with N[S_B] = -I. Every
candidate S is x0 + N t with N_S t = -x0_S (n x n: n = 1 a division, n = 2 Cramer's rule, batched), and by
Jacobi's complementary-minor identity |det J_K| = |det J_B| |det N_S| for its kept columns K, so all C
determinants cost nothing more. B stays the previous call's B while its Hadamard ratio is at least a tenth
of the best candidate's (and above the threshold); otherwise B is re-chosen from a batched
``np.linalg.det`` of all candidates (a second LU; on consecutive control ticks this is rare).

Skipping singular candidates: each candidate's Hadamard ratio h = |det J_K| / prod_{i in K} ||J_i|| lies in
[0, 1]; a candidate with h < ``min_hadamard`` (default 1e-4) is skipped. For unit columns kappa(A) < 2 / h
(Guggenheimer, Edelman & Johnson, "A simple estimate of the condition number of a linear system", College
Math. J. 26(1), 1995), so every kept candidate has a column-scaled condition number below
2 / min_hadamard = 2e4. When no candidate is well-conditioned (J itself singular) the resolver falls back to
damped least squares (app/control/resolvers/dls.py) and reports candidate -1.
"""

from __future__ import annotations

import functools
import itertools
import math

import eigenpy
import numpy as np

from app.control.resolvers.base import Resolver, ResolverInput, ResolverResult
from app.control.resolvers.criteria import SelectionCriterion, make_criterion
from app.control.resolvers.dls import damped_solve
from app.control.resolvers.kinematics import TASK_DIM
from app.core.errors import ConfigError

DEFAULT_MIN_HADAMARD = 1e-4  # skip candidates with h below this (column-scaled condition number > 2e4)
REBASE_FACTOR = 0.1  # re-choose B when its Hadamard ratio falls below this share of the best candidate's


class SeedResolver(Resolver):
    """Lock-n-joints candidates chosen by a criterion.

    ``candidate`` is the locked joint's index for n = 1, the index into ``itertools.combinations(range(j), n)``
    for n >= 2 (``info["locked_k"]`` names the joints), and -1 for n = 0 or a fallback.

    Args:
        criterion: a :class:`SelectionCriterion` or its registered name (default the dissertation's "max_abs").
        min_hadamard: Hadamard-ratio threshold in (0, 1) below which a candidate is skipped.
    """

    name = "seed"

    def __init__(self, criterion: str | SelectionCriterion = "max_abs",
                 min_hadamard: float = DEFAULT_MIN_HADAMARD) -> None:
        if not 0.0 < min_hadamard < 1.0:
            raise ConfigError(f"min_hadamard must lie in (0, 1), got {min_hadamard!r}")
        self.criterion = make_criterion(criterion) if isinstance(criterion, str) else criterion
        self.min_hadamard = float(min_hadamard)
        self._tables: dict[int, _Table] = {}

    def reset(self) -> None:
        for table in self._tables.values():
            table.base = 0

    def solve(self, problem: ResolverInput) -> ResolverResult:
        jac, dx = problem.jacobian, problem.twist
        j = jac.shape[1]
        t = self._tables.get(j) or self._table(j)
        norm2 = np.add.reduce(jac * jac)  # (j,) squared column norms
        threshold = self.min_hadamard**2
        ratios, x0, null = t.from_base(jac, dx, norm2)  # squared Hadamard ratios (C,)
        base_ratio = ratios[t.base]
        if not (base_ratio >= threshold and base_ratio >= REBASE_FACTOR**2 * ratios.max()):  # NaN: rebase
            direct = np.linalg.det(jac.T[t.kept])  # (C,) from C LUs
            direct2 = direct * direct / norm2[t.kept].prod(axis=1)
            t.base = int(direct2.argmax())
            if not direct2[t.base] >= threshold:
                qd, _, _ = damped_solve(jac, dx)
                return ResolverResult(qd, -1, {"candidates": 0.0, "fallback": 1.0})
            ratios, x0, null = t.from_base(jac, dx, norm2)
        ok = ratios >= threshold  # (C,)
        sols = t.candidates(x0, null, ok)  # (C, j); rows not ok are meaningless
        if ok.all():
            count, choice = len(ok), int(self.criterion.cost(problem, sols).argmin())
        else:
            valid = t.index[ok]
            count, choice = valid.size, int(valid[self.criterion.cost(problem, sols[ok]).argmin()])
        info = {"candidates": float(count), "fallback": 0.0, **t.info[choice]}
        return ResolverResult(sols[choice], -1 if t.n == 0 else choice, info)

    def _table(self, j: int) -> _Table:
        if j < TASK_DIM:
            raise ConfigError(f"the seed resolver needs >= {TASK_DIM} joints for a 6-D twist, got {j}")
        table = self._tables[j] = _Table(j)
        return table


class _Table:
    """Candidates of a j-joint arm and the current base candidate B.

    Attributes:
        n: redundant joints j - 6; locked (C, n), kept (C, 6): joint indices held still / used per candidate.
        info: per-candidate ``locked_k`` entries; base: index of B.
        system (j, j), rhs (j, n + 1): A = [J; E^T] and [[0, dx], [-I, 0]] (rows below 6 fixed by B).
    """

    def __init__(self, j: int) -> None:
        self.j, self.n = j, j - TASK_DIM
        self.locked, self.kept, self.info = _candidate_indices(j)
        self.index = np.arange(len(self.kept))
        self.rows = self.index[:, None]
        self.system = np.zeros((j, j))
        self.rhs = np.zeros((j, self.n + 1))
        self.rhs[TASK_DIM:, : self.n] = -np.eye(self.n)
        self.base = 0

    @property
    def base(self) -> int:
        """Index of the base candidate B."""
        return self._base

    @base.setter
    def base(self, index: int) -> None:
        self._base = index
        self.system[TASK_DIM:] = 0.0
        self.system[TASK_DIM + np.arange(self.n), self.locked[index]] = 1.0

    def from_base(self, jac: np.ndarray, dx: np.ndarray,
                  norm2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Squared Hadamard ratios (C,), x0 (j,) and null (j, n) from one LU of A = [J; E^T]."""
        self.system[:TASK_DIM] = jac
        self.rhs[:TASK_DIM, self.n] = dx
        lu = eigenpy.PartialPivLU(self.system)
        det = lu.determinant()  # +-det J_B
        if det == 0.0:  # B exactly singular: all-zero ratios make the caller re-choose B
            return np.zeros(len(self.kept)), np.zeros(self.j), np.zeros((self.j, self.n))
        # (j, n + 1): the null basis (J @ null == 0, null[S_B] == -I), then x0
        solution = lu.solve(self.rhs).reshape(self.j, self.n + 1)
        null, x0 = solution[:, : self.n], solution[:, self.n]
        scale = det * det / math.prod(norm2.tolist())  # (|det J_B| / prod of every column norm)^2
        if self.n == 1:  # det N_S = null[i] for candidate i; prod over K_i of norms = prod(norms) / norms[i]
            nu = solution[:, 0]
            return nu * nu * norm2 * scale, x0, null
        minors = _det(null[self.locked])  # (C,): det N_S of every candidate (Jacobi: prop. to det J_K)
        return minors * minors * norm2[self.locked].prod(axis=1) * scale, x0, null

    def candidates(self, x0: np.ndarray, null: np.ndarray, ok: np.ndarray) -> np.ndarray:
        """Every candidate's joint velocities (C, j), exactly zero at its locked joints (rows not ``ok``:
        meaningless)."""
        if self.n == 0:
            return x0[None, :]
        if self.n == 1:  # row i locks joint i: x0 - (x0_i / null_i) null
            nu = null[:, 0]
            sols = x0 - np.multiply.outer(np.divide(x0, nu, out=np.zeros(self.j), where=ok), nu)  # (j, j)
            sols.reshape(-1)[:: self.j + 1] = 0.0
            return sols
        sub = null[self.locked]  # (C, n, n): N_S
        rhs = -x0[self.locked]  # (C, n)
        if self.n == 2:  # Cramer's rule, batched
            a, b, c, d = sub[:, 0, 0], sub[:, 0, 1], sub[:, 1, 0], sub[:, 1, 1]
            det = a * d - b * c + ~ok
            t = np.stack([rhs[:, 0] * d - b * rhs[:, 1], a * rhs[:, 1] - c * rhs[:, 0]], axis=1) / det[:, None]
        else:
            t = np.zeros_like(rhs)
            t[ok] = np.linalg.solve(sub[ok], rhs[ok][..., None])[..., 0]
        sols = x0 + t @ null.T  # (C, j)
        sols[self.rows, self.locked] = 0.0
        return sols


@functools.cache
def _candidate_indices(j: int) -> tuple[np.ndarray, np.ndarray, tuple[dict[str, float], ...]]:
    """locked (C, n) and kept (C, 6) joint indices of every candidate of a j-joint arm, and its info entries."""
    combos = list(itertools.combinations(range(j), j - TASK_DIM))
    locked = np.array(combos, dtype=int).reshape(len(combos), j - TASK_DIM)
    kept = np.array([[i for i in range(j) if i not in row] for row in combos], dtype=int)
    locked.flags.writeable = kept.flags.writeable = False
    return locked, kept, tuple({f"locked_{k}": float(v) for k, v in enumerate(row)} for row in combos)


def _det(sub: np.ndarray) -> np.ndarray:
    """Determinants (C,) of a stack of n x n matrices (C, n, n), closed form for n <= 2."""
    if sub.shape[1] == 0:
        return np.ones(sub.shape[0])
    if sub.shape[1] == 2:
        return sub[:, 0, 0] * sub[:, 1, 1] - sub[:, 0, 1] * sub[:, 1, 0]
    return np.linalg.det(sub)
