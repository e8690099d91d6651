"""The Flores et al. (2011) normal contact force with hysteresis damping (eqs. (9)-(10)).

    f_n = K δⁿ + χ δⁿ δ̇,    χ = 8 (1 − Cr) K / (5 Cr δ̇⁽⁻⁾)

so f_n = K δⁿ (1 + 8 (1 − Cr) δ̇ / (5 Cr δ̇⁽⁻⁾)), clamped to f_n ≥ 0 (a contact never pulls).
δ is the penetration depth, δ̇ its rate (positive while approaching), δ̇⁽⁻⁾ the approach speed
when the pair first touched, Cr the coefficient of restitution and K the Hertz stiffness of
:func:`hrsm.contact.stiffness.hertz_stiffness`.

The impact speed is floored at :data:`IMPACT_SPEED_FLOOR`: χ ∝ 1/δ̇⁽⁻⁾ diverges for a contact
that starts at zero approach speed (a grazing or sliding start), which would make the damping
term dominate and the ODE stiff. The floor only changes impacts slower than it, whose energy
is negligible (a 2 kg link at 1 cm/s carries 0.1 mJ): they are damped less than Cr says.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hrsm.errors import InvalidParameterError
from hrsm.validation import finite, positive

__all__ = ["IMPACT_SPEED_FLOOR", "flores_normal_force", "hysteresis_damping"]

#: Floor on the stored impact speed δ̇⁽⁻⁾ in [m/s]. Chosen 1 cm/s: ten times below the slowest
#: impact of the restitution test (5 cm/s) and the Stribeck velocity (0.1 m/s), and large
#: enough that χ δ̇ stays comparable to K for the slow approaches of a wrapping arm.
IMPACT_SPEED_FLOOR = 1e-2


def _array(name: str, value: npt.ArrayLike) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if not np.isfinite(array).all():
        raise InvalidParameterError(name, array.tolist(), "finite numbers")
    return array


def _restitution(value: object) -> float:
    restitution = finite("restitution", value)
    if not 0.0 < restitution <= 1.0:
        raise InvalidParameterError("restitution", value, "a number in (0, 1]")
    return restitution


def hysteresis_damping(
    stiffness: npt.ArrayLike,
    restitution: float,
    impact_speed: npt.ArrayLike,
    impact_speed_floor: float = IMPACT_SPEED_FLOOR,
) -> np.ndarray:
    """Hysteresis damping factor χ = 8 (1 − Cr) K / (5 Cr δ̇⁽⁻⁾). Paper eq. (10).

    Args:
        stiffness: K in [N/m^n], > 0, scalar or shape (n_pairs,).
        restitution: Cr in (0, 1].
        impact_speed: δ̇⁽⁻⁾ in [m/s], ≥ 0, scalar or shape (n_pairs,); floored at
            ``impact_speed_floor``.
        impact_speed_floor: Lower bound on δ̇⁽⁻⁾ in [m/s], > 0.

    Returns:
        χ in [N s/m^(n+1)], shape of the broadcast inputs.
    """
    K = _array("stiffness", stiffness)
    if (K <= 0.0).any():
        raise InvalidParameterError("stiffness", K.tolist(), "numbers > 0 [N/m^n]")
    cr = _restitution(restitution)
    floor = positive("impact_speed_floor", impact_speed_floor)
    speed = _array("impact_speed", impact_speed)
    if (speed < 0.0).any():
        raise InvalidParameterError("impact_speed", speed.tolist(), "numbers >= 0 [m/s]")
    return 8.0 * (1.0 - cr) * K / (5.0 * cr * np.maximum(speed, floor))


def flores_normal_force(
    stiffness: npt.ArrayLike,
    depth: npt.ArrayLike,
    depth_rate: npt.ArrayLike,
    impact_speed: npt.ArrayLike,
    restitution: float,
    exponent: float,
    impact_speed_floor: float = IMPACT_SPEED_FLOOR,
) -> np.ndarray:
    """Normal contact force f_n = K δⁿ (1 + 8 (1 − Cr) δ̇ / (5 Cr δ̇⁽⁻⁾)) ≥ 0. Eqs. (9)-(10).

    Vectorised over contact pairs; every array argument broadcasts against the others. The
    reference of the compiled hot path (:func:`hrsm.contact.kernel.contact_forces`), which
    runs the same operations on scalars.

    Args:
        stiffness: Hertz stiffness K in [N/m^n], > 0, scalar or shape (n_pairs,).
        depth: Penetration depth δ in [m], shape (n_pairs,). Negative depths (separated
            pairs) give zero force.
        depth_rate: δ̇ in [m/s], positive while approaching, shape (n_pairs,).
        impact_speed: δ̇⁽⁻⁾ in [m/s], ≥ 0, the approach speed stored when the pair first
            touched, shape (n_pairs,). Floored at ``impact_speed_floor``.
        restitution: Coefficient of restitution Cr in (0, 1] (Table 3: 0.7).
        exponent: n in eq. (9), > 0 (Table 3: 1.5).
        impact_speed_floor: Lower bound on δ̇⁽⁻⁾ in [m/s], > 0; see the module docstring.

    Returns:
        f_n in [N], ≥ 0, shape of the broadcast inputs.

    Raises:
        InvalidParameterError: A non-finite input, K ≤ 0, Cr outside (0, 1], n ≤ 0, or a
            negative impact speed; the message names the argument.
    """
    n = positive("exponent", exponent)
    cr = _restitution(restitution)
    floor = positive("impact_speed_floor", impact_speed_floor)
    K = _array("stiffness", stiffness)
    if (K <= 0.0).any():
        raise InvalidParameterError("stiffness", K.tolist(), "numbers > 0 [N/m^n]")
    speed = _array("impact_speed", impact_speed)
    if (speed < 0.0).any():
        raise InvalidParameterError("impact_speed", speed.tolist(), "numbers >= 0 [m/s]")
    depth = _array("depth", depth)
    depth_rate = _array("depth_rate", depth_rate)
    chi_over_K = 8.0 * (1.0 - cr) / (5.0 * cr * np.maximum(speed, floor))
    force = K * np.maximum(depth, 0.0) ** n * (1.0 + chi_over_K * depth_rate)
    return np.maximum(force, 0.0)
