"""The compiled projections equal their numpy references (1e-12, seeded SPD matrices and rows)."""

from __future__ import annotations

import numpy as np
import pytest

from hrsm.control.mass import MassSolver
from hrsm.control.projection import DEFAULT_DAMPING_THRESHOLD
from hrsm.control.projection_kernel import (
    axis_projection_kernel,
    constraint_projection_kernel,
    damped_spd_inverse_kernel,
)
from tests.reference import projection as reference

TOLERANCE = 1e-12


def _spd(rng: np.random.Generator, n: int) -> np.ndarray:
    root = rng.standard_normal((n, n))
    return root @ root.T + 0.5 * n * np.eye(n)


def _compiled(kernel, M: np.ndarray, rows: np.ndarray, torques: np.ndarray) -> np.ndarray:
    """``kernel(L⁻¹, rows, torques, threshold, out)`` as the compiled laws call it; ``out``."""
    out = np.empty(torques.shape)
    lower_inverse = MassSolver(M).lower_inverse
    assert kernel(lower_inverse, rows, torques, DEFAULT_DAMPING_THRESHOLD, out)
    return out


def _close(actual: np.ndarray, expected: np.ndarray) -> bool:
    scale = max(1.0, float(np.max(np.abs(expected))))
    return float(np.max(np.abs(actual - expected))) <= TOLERANCE * scale


@pytest.mark.parametrize("seed", range(5))
def test_mass_factor_is_the_inverse_cholesky_factor(seed: int) -> None:
    rng = np.random.default_rng(seed)
    M = _spd(rng, 24)
    solver = MassSolver(M)
    assert _close(solver.lower_inverse, np.linalg.inv(np.linalg.cholesky(M)))
    B = rng.standard_normal((24, 3))
    assert _close(solver.solve(B), np.linalg.solve(M, B))


def test_an_indefinite_matrix_falls_back_to_lu() -> None:
    rng = np.random.default_rng(1)
    M = _spd(rng, 6)
    M[0, 0] = -M[0, 0]
    solver = MassSolver(M)
    assert solver.lower_inverse is None
    B = rng.standard_normal(6)
    assert _close(solver.solve(B), np.linalg.solve(M, B))


@pytest.mark.parametrize("rows", [1, 2, 4, 6])
@pytest.mark.parametrize("seed", range(4))
def test_compiled_constraint_projection_equals_the_array_form(rows: int, seed: int) -> None:
    rng = np.random.default_rng(100 * rows + seed)
    n = 24
    M = _spd(rng, n)
    A = rng.standard_normal((rows, n))
    if rows > 1 and seed % 2:  # nearly parallel rows: the variable damping acts
        A[1] = A[0] * (1.0 + 1e-9)
    tau = rng.standard_normal(n)
    expected = reference.apply_constraint_projector(M, A, tau)
    assert _close(_compiled(constraint_projection_kernel, M, A, tau), expected)


@pytest.mark.parametrize("seed", range(6))
def test_compiled_axis_projections_equal_the_array_form(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 24
    M = _spd(rng, n)
    J = rng.standard_normal((3, n))
    if seed == 0:
        J[2] = 0.0  # a zero row: S = 0, nothing removed along z
    torques = rng.standard_normal((n, 3))
    expected = reference.apply_axis_projectors(M, J, torques)
    assert _close(_compiled(axis_projection_kernel, M, J, torques), expected)


@pytest.mark.parametrize("k", [1, 2, 3, 6])
@pytest.mark.parametrize("seed", range(3))
def test_damped_inverse_equals_the_reference(k: int, seed: int) -> None:
    rng = np.random.default_rng(10 * k + seed)
    root = rng.standard_normal((k, k))
    S = root @ root.T
    if k > 1 and seed == 1:  # rank-deficient: the damping acts
        S[-1] = S[0]
        S[:, -1] = S[:, 0]
    expected = reference.damped_spd_inverse(S)
    threshold = DEFAULT_DAMPING_THRESHOLD
    assert _close(damped_spd_inverse_kernel(S, threshold, np.empty_like(S)), expected)
    assert not damped_spd_inverse_kernel(np.zeros((k, k)), threshold, np.empty((k, k))).any()
