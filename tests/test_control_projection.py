"""Constraint projections and the dynamically consistent pseudo-inverse (eqs. 22, 32, 37, 52-54).

All four identities the issue lists hold exactly for P = I − Aᵀ(AM⁻¹Aᵀ)⁻¹AM⁻¹:
P² = P, P Aᵀ = 0, A M⁻¹ P = 0 and P M = M Pᵀ.
"""

from __future__ import annotations

import numpy as np
import pytest

from hrsm.control.mass import MassSolver
from hrsm.errors import InvalidParameterError
from hrsm.model import Robot
from tests.reference.projection import (
    apply_axis_projectors,
    apply_constraint_projector,
    axis_projectors,
    constraint_projector,
    damped_spd_inverse,
    dynamically_consistent_pinv,
    null_space_projector,
)


def _spd(rng: np.random.Generator, n: int) -> np.ndarray:
    B = rng.standard_normal((n, n))
    return B @ B.T + n * np.eye(n)


@pytest.mark.parametrize(("n", "k"), [(5, 1), (9, 3), (24, 6)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_projector_identities_on_random_spd(n: int, k: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    M = _spd(rng, n)
    A = rng.standard_normal((k, n))
    P = constraint_projector(M, A)
    Minv = np.linalg.inv(M)
    scale = np.abs(P).max()
    assert np.abs(P @ P - P).max() < 1e-10 * scale, "P² ≠ P"
    assert np.abs(P @ A.T).max() < 1e-10 * scale * np.abs(A).max(), "P Aᵀ ≠ 0"
    assert np.abs(A @ Minv @ P).max() < 1e-10 * scale, "A M⁻¹ P ≠ 0"
    assert np.abs(P @ M - M @ P.T).max() < 1e-10 * np.abs(M).max() * scale, "P M ≠ M Pᵀ"
    assert np.linalg.matrix_rank(P, tol=1e-8) == n - k, "rank P ≠ n − k"
    reference = np.eye(n) - A.T @ np.linalg.inv(A @ Minv @ A.T) @ A @ Minv
    assert np.abs(P - reference).max() < 1e-10 * scale, "P differs from the explicit formula"


def test_projector_on_the_paper_mass_matrix(rng: np.random.Generator) -> None:
    robot = Robot.paper(2)
    q = robot.random_configuration(rng, 0.5)
    M = robot.mass_matrix(q)[np.ix_(robot.joint_v_indices, robot.joint_v_indices)]
    A = rng.standard_normal((1, robot.n_links))
    P = constraint_projector(M, A)
    assert np.abs(P @ P - P).max() < 1e-10 * np.abs(P).max(), "P² ≠ P on the robot's M"
    assert np.abs(A @ np.linalg.solve(M, P)).max() < 1e-10 * np.abs(P).max(), "A M⁻¹ P ≠ 0"


def test_pseudo_inverse_is_dynamically_consistent(rng: np.random.Generator) -> None:
    n, m = 12, 4
    M = _spd(rng, n)
    J = rng.standard_normal((m, n))
    pinv = dynamically_consistent_pinv(M, J)
    Minv = np.linalg.inv(M)
    assert np.abs(J @ pinv - np.eye(m)).max() < 1e-10, "J J^# ≠ I"
    explicit = Minv @ J.T @ np.linalg.inv(J @ Minv @ J.T)
    assert np.abs(pinv - explicit).max() < 1e-10 * np.abs(explicit).max(), "J^# ≠ M⁻¹Jᵀ(JM⁻¹Jᵀ)⁻¹"
    N = null_space_projector(M, J)
    tau = rng.standard_normal(n)
    assert np.abs(J @ Minv @ N @ tau).max() < 1e-10 * np.abs(tau).max(), "J M⁻¹ N τ ≠ 0"
    assert np.abs(N - (np.eye(n) - J.T @ pinv.T)).max() < 1e-10, "N ≠ I − Jᵀ (J^#)ᵀ"


def test_rank_deficient_constraint_is_damped_not_a_crash(rng: np.random.Generator) -> None:
    n = 8
    M = _spd(rng, n)
    a = rng.standard_normal(n)
    P_single = constraint_projector(M, a)
    P_repeated = constraint_projector(M, np.vstack([a, 2.0 * a]))
    assert np.all(np.isfinite(P_repeated)), "a repeated row gave non-finite entries"
    assert np.abs(P_repeated - P_single).max() < 1e-6, "two parallel rows ≠ one row"
    P_zero_row = constraint_projector(M, np.vstack([a, np.zeros(n)]))
    assert np.abs(P_zero_row - P_single).max() < 1e-6, "a zero row changed the projector"
    assert np.array_equal(constraint_projector(M, np.zeros((2, n))), np.eye(n)), "A = 0 ≠> P = I"


def test_damped_inverse_is_exact_when_well_conditioned(rng: np.random.Generator) -> None:
    S = _spd(rng, 4)
    assert np.abs(damped_spd_inverse(S) @ S - np.eye(4)).max() < 1e-12


def test_axis_projectors_remove_the_axis_acceleration(rng: np.random.Generator) -> None:
    """A_a M⁻¹ P_a = 0: P_a τ cannot accelerate C_j along a (the note on eq. 55)."""
    n = 10
    M = _spd(rng, n)
    J = rng.standard_normal((3, n))
    projectors = axis_projectors(M, J)
    for axis, P in enumerate(projectors):
        expected = constraint_projector(M, J[axis])
        assert np.abs(P - expected).max() < 1e-12, f"P_{'xyz'[axis]} ≠ projector of row {axis}"
        assert np.abs(J[axis] @ np.linalg.solve(M, P)).max() < 1e-10


def test_shape_errors_name_the_argument() -> None:
    with pytest.raises(InvalidParameterError, match=r"A = \(2, 4\)"):
        constraint_projector(np.eye(5), np.ones((2, 4)))
    with pytest.raises(InvalidParameterError, match="M"):
        constraint_projector(np.ones((3, 4)), np.ones((1, 4)))
    with pytest.raises(InvalidParameterError, match="J_linear"):
        axis_projectors(np.eye(4), np.ones((2, 4)))


def test_mass_solver_is_shared_and_matches_the_matrix_forms(rng: np.random.Generator) -> None:
    """Every function takes the MassSolver for M and gives what it gives for M itself."""
    n = 12
    M = _spd(rng, n)
    solver = MassSolver(M)
    B = rng.standard_normal((n, 4))
    assert np.allclose(solver.solve(B), np.linalg.solve(M, B), rtol=1e-12, atol=1e-14)
    assert np.allclose(solver.solve(B[:, 0]), np.linalg.solve(M, B[:, 0]), atol=1e-14)
    A, J = rng.standard_normal((2, n)), rng.standard_normal((3, n))
    assert np.allclose(constraint_projector(solver, A), constraint_projector(M, A), atol=1e-13)
    assert np.allclose(null_space_projector(solver, J), null_space_projector(M, J), atol=1e-13)
    pinv = dynamically_consistent_pinv(solver, J)
    assert np.allclose(pinv, dynamically_consistent_pinv(M, J), atol=1e-13)
    for P, Q in zip(axis_projectors(solver, J), axis_projectors(M, J), strict=True):
        assert np.allclose(P, Q, atol=1e-13)
    not_spd = np.diag([1.0, -2.0, 3.0])  # LU falls back
    assert np.allclose(MassSolver(not_spd).solve(np.ones(3)), [1.0, -0.5, 1.0 / 3.0])


def test_applied_projectors_equal_the_formed_ones(rng: np.random.Generator) -> None:
    n = 15
    M = _spd(rng, n)
    tau = rng.standard_normal(n)
    for k in (1, 4):
        A = rng.standard_normal((k, n))
        expected = constraint_projector(M, A) @ tau
        assert np.allclose(apply_constraint_projector(M, A, tau), expected, atol=1e-12)
    J = rng.standard_normal((3, n))
    torques = rng.standard_normal((n, 3))
    expected = np.column_stack([P @ torques[:, a] for a, P in enumerate(axis_projectors(M, J))])
    assert np.allclose(apply_axis_projectors(MassSolver(M), J, torques), expected, atol=1e-12)
    with pytest.raises(InvalidParameterError, match="axis_torques"):
        apply_axis_projectors(M, J, torques[:, :2])


@pytest.mark.parametrize("value", [2.5, 1e-3, 0.0, 1e-320])
@pytest.mark.parametrize("threshold", [1e-6, 2.0])
def test_one_by_one_damped_inverse_is_the_eigen_formula(value: float, threshold: float) -> None:
    """The 1×1 shortcut gives the module docstring's formula on its one eigenvalue."""
    eigenvalue = max(value, 0.0)
    if eigenvalue <= np.finfo(float).tiny:
        expected = 0.0
    else:
        epsilon = threshold * eigenvalue
        rho2 = epsilon**2 * (1.0 - (eigenvalue / epsilon) ** 2) if eigenvalue < epsilon else 0.0
        expected = 1.0 / eigenvalue if rho2 == 0.0 else eigenvalue / (eigenvalue**2 + rho2)
    result = damped_spd_inverse(np.array([[value]]), threshold)
    assert result.shape == (1, 1) and result[0, 0] == expected
