"""Small validators shared by the parameter dataclasses: each raises InvalidParameterError."""

from __future__ import annotations

import math

import numpy as np

from hrsm.errors import InvalidParameterError

_ADD = np.add.reduce

__all__ = ["Vector3", "all_finite", "check_com_inertia", "finite", "positive", "vector3"]

Vector3 = tuple[float, float, float]


def all_finite(array: np.ndarray) -> bool:
    """Whether every entry of a float array is finite (one reduction: cheaper than isfinite).

    NaN and ±inf propagate into the sum; a finite sum overflowing (entries ~1e308) also
    reads as non-finite, which no physical quantity here reaches.
    """
    return math.isfinite(_ADD(array, axis=None))


def finite(field_name: str, value: object) -> float:
    """Return ``value`` as a finite float, else raise naming ``field_name``."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidParameterError(field_name, value, "a finite number") from None
    if not math.isfinite(number):
        raise InvalidParameterError(field_name, value, "a finite number")
    return number


def positive(field_name: str, value: object) -> float:
    """Return ``value`` as a finite float > 0, else raise naming ``field_name``."""
    number = finite(field_name, value)
    if number <= 0.0:
        raise InvalidParameterError(field_name, value, "a finite number > 0")
    return number


def vector3(field_name: str, value: object) -> Vector3:
    """Return ``value`` as a tuple of three finite floats, else raise naming ``field_name``."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidParameterError(field_name, value, "three finite numbers") from None
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise InvalidParameterError(field_name, value, "three finite numbers")
    return (float(array[0]), float(array[1]), float(array[2]))


def check_com_inertia(field_name: str, inertia: np.ndarray) -> None:
    """Raise unless ``inertia`` (3x3, about the COM) is symmetric positive definite and physical.

    Physical means the principal moments satisfy the triangle inequality
    I_a + I_b >= I_c, which every real mass distribution obeys.
    """
    if not np.allclose(inertia, inertia.T, rtol=0.0, atol=1e-12):
        raise InvalidParameterError(field_name, inertia.tolist(), "a symmetric 3x3 matrix")
    moments = np.linalg.eigvalsh(inertia)
    if moments[0] <= 0.0:
        raise InvalidParameterError(
            field_name,
            inertia.tolist(),
            f"positive definite about the centre of mass (principal moments {moments.tolist()})",
        )
    tolerance = 1e-12 * float(moments.sum())
    if moments[0] + moments[1] < moments[2] - tolerance:
        raise InvalidParameterError(
            field_name,
            inertia.tolist(),
            "principal moments satisfying the triangle inequality I1 + I2 >= I3 "
            f"(got {moments.tolist()})",
        )
