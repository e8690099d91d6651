"""The compiled observed-axis end points equal the array form bit for bit (seeded poses)."""

from __future__ import annotations

import numpy as np
import pytest

from hrsm.errors import InvalidStateError
from hrsm.geometry import pose_axis_segment
from tests.reference.geometry import pose_axis_segment as pose_axis_segment_reference


def test_compiled_pose_axis_equals_the_array_form() -> None:
    rng = np.random.default_rng(17)
    for _ in range(200):
        quaternion = rng.standard_normal(4)
        quaternion /= np.linalg.norm(quaternion)
        quaternion *= 1.0 + 1e-7 * rng.standard_normal()  # renormalised by both
        pose = np.concatenate((rng.uniform(-5.0, 5.0, 3), quaternion))
        length = float(rng.uniform(0.1, 2.0))
        for got, expected in zip(
            pose_axis_segment(pose, length), pose_axis_segment_reference(pose, length), strict=True
        ):
            np.testing.assert_array_equal(got, expected)


def test_a_bad_quaternion_still_raises() -> None:
    for quaternion in ([0.0, 0.0, 0.0, 1.1], [0.0, np.nan, 0.0, 1.0]):
        with pytest.raises(InvalidStateError, match="quaternion"):
            pose_axis_segment(np.array([0.0, 0.0, 0.0, *quaternion]), 0.6)
