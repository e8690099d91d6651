"""hrsm.primitives and hrsm.jit.as_struct against independent forms (numpy, Pinocchio)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin
import pytest

from hrsm.geometry import closest_points_segments
from hrsm.jit import KernelStruct, as_struct, njit
from hrsm.primitives import (
    cholesky_lower_of_block,
    cholesky_solve_vector,
    damped_inverse_scalar,
    rotation_of_quaternion,
    segment_closest_parameters,
    shifted_point_column,
)


def test_closest_parameters_match_the_checked_geometry() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        a0, a1, b0, b1 = rng.normal(size=(4, 3))
        if rng.random() < 0.2:  # parallel pairs
            b1 = b0 + 0.7 * (a1 - a0)
        s, t = segment_closest_parameters(tuple(a1 - a0), tuple(b1 - b0), tuple(a0 - b0))
        reference = closest_points_segments(a0, a1, b0, b1)
        p_a, p_b = a0 + s * (a1 - a0), b0 + t * (b1 - b0)
        assert np.linalg.norm(p_a - p_b) == pytest.approx(reference.distance[0], abs=1e-12)
        assert 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0


def test_shifted_column_is_the_point_jacobian_of_pinocchio() -> None:
    model = pin.buildSampleModelManipulator()
    data = model.createData()
    q = pin.randomConfiguration(model)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    joint = model.njoints - 1
    J = pin.getJointJacobian(model, data, joint, pin.WORLD)
    point = data.oMi[joint].act(np.array([0.1, -0.2, 0.3]))
    placement = pin.SE3(np.eye(3), point)
    expected = placement.toActionMatrixInverse() @ J  # the twist at the point, world-aligned
    got = np.array([shifted_point_column(J, c, tuple(point)) for c in range(model.nv)]).T
    np.testing.assert_allclose(got, expected, atol=1e-12)


def test_rotation_is_eigen_s() -> None:
    rng = np.random.default_rng(5)
    for _ in range(20):
        x, y, z, w = rng.normal(size=4) / 2.0
        out = np.empty((3, 3))
        norm = np.sqrt(x * x + y * y + z * z + w * w)
        rotation_of_quaternion((x / norm, y / norm, z / norm, w / norm), out)
        np.testing.assert_allclose(
            out, pin.Quaternion(w, x, y, z).normalized().matrix(), atol=1e-14
        )


def test_damped_inverse_scalar() -> None:
    assert damped_inverse_scalar(4.0, 1e-3) == 0.25
    assert damped_inverse_scalar(-1.0, 1e-3) == 0.0
    # above 1 the threshold damps every value: λ / (λ² + ε²(1 − (λ/ε)²))
    lam, eps = 2.0, 2.0 * 2.0
    assert damped_inverse_scalar(lam, 2.0) == pytest.approx(lam / (lam**2 + eps**2 - lam**2))


def test_cholesky_of_a_block_solves_it() -> None:
    rng = np.random.default_rng(7)
    B = rng.normal(size=(8, 8))
    M = B @ B.T + 8 * np.eye(8)
    at = np.array([1, 3, 4, 6])
    L = np.zeros((4, 4))
    assert cholesky_lower_of_block(M, at, L)
    np.testing.assert_allclose(np.tril(L), np.linalg.cholesky(M[np.ix_(at, at)]), atol=1e-13)
    b = rng.normal(size=4)
    x, scratch = np.empty(4), np.empty(4)
    cholesky_solve_vector(L, b, scratch, x)
    np.testing.assert_allclose(M[np.ix_(at, at)] @ x, b, atol=1e-12)
    assert not cholesky_lower_of_block(-M, at, L)


class _Fields(NamedTuple):
    gain: np.ndarray
    out: np.ndarray
    count: int
    on: bool


@njit(cache=True)
def _scaled_sum(fields, factor):
    total = 0.0
    for i in range(fields.gain.shape[0]):
        fields.out[i] = fields.gain[i] * factor
        total += fields.out[i]
    return total + fields.count if fields.on else total


def test_a_struct_shares_the_named_tuple_s_arrays() -> None:
    fields = _Fields(gain=np.arange(3.0), out=np.zeros(3), count=2, on=True)
    struct = as_struct(fields)
    assert isinstance(struct, KernelStruct)
    assert _scaled_sum(struct, 2.0) == _scaled_sum(fields, 2.0) == 8.0
    np.testing.assert_array_equal(fields.out, [0.0, 2.0, 4.0])  # written through the struct
    with pytest.raises(TypeError, match="NamedTuple"):
        as_struct((1.0, 2.0))
