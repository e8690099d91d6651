"""hrsm.geometry's compiled forms in numpy: the readable references of its kernels."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hrsm.geometry import axis_segment, quaternion_to_matrix


def pose_axis_segment(pose: npt.ArrayLike, length: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`hrsm.geometry.pose_axis_segment` by the array forms (Pinocchio's R)."""
    pose = np.asarray(pose, dtype=float)
    return axis_segment(pose[:3], quaternion_to_matrix(pose[3:7])[:, 2], length)
