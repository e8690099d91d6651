"""Coulomb-Stribeck friction, regularised at zero slip (paper §3.2, Table 3).

    μ(v) = μd + (μs − μd) exp(−(|v| / v_s)^δs)
    f_t = −μ(|v_t|) f_n tanh(|v_t| / v_ε) v_t / |v_t|

The tanh factor makes the force a continuous (and smooth) function of the slip velocity v_t,
zero at v_t = 0 and within 0.1 % of the Coulomb-Stribeck value above 4 v_ε. Below v_ε the
contact behaves as a stiff viscous damper of coefficient μs f_n / v_ε, which is how
"sticking" is represented: |v_t| < v_ε is reported as sticking.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hrsm.errors import InvalidParameterError
from hrsm.params import ContactMaterial
from hrsm.validation import positive

__all__ = [
    "FRICTION_REGULARISATION_VELOCITY",
    "stribeck_friction_coefficient",
    "stribeck_friction_force",
]

#: Regularisation velocity v_ε in [m/s]. Chosen 1 cm/s: a tenth of the Stribeck velocity
#: (0.1 m/s, Table 3), so the static peak μs is still reached (μ f_n tanh = 0.96 μs f_n at
#: 2 v_ε), while the sticking damper μs f_n / v_ε (400 N s/m at 10 N) keeps an explicit RK4
#: step of 1 ms stable on a 2 kg link.
FRICTION_REGULARISATION_VELOCITY = 1e-2

_TINY = np.finfo(float).tiny


def stribeck_friction_coefficient(speed: npt.ArrayLike, material: ContactMaterial) -> np.ndarray:
    """Stribeck friction coefficient μ(v) = μd + (μs − μd) exp(−(|v|/v_s)^δs).

    Args:
        speed: Slip speed |v_t| in [m/s], any shape (the sign is ignored).
        material: μd, μs, δs and v_s (Table 3).

    Returns:
        μ, dimensionless, in [μd, μs], the shape of ``speed``.
    """
    v = np.abs(np.asarray(speed, dtype=float))
    if not np.isfinite(v).all():
        raise InvalidParameterError("speed", v.tolist(), "finite numbers [m/s]")
    return _stribeck_coefficient(v, material)


def _stribeck_coefficient(speed: np.ndarray, material: ContactMaterial) -> np.ndarray:
    mu_d = material.dynamic_friction
    mu_s = material.static_friction
    ratio = speed / material.stribeck_velocity
    return mu_d + (mu_s - mu_d) * np.exp(-(ratio**material.stribeck_exponent))


def stribeck_friction_force(
    tangential_velocity: npt.ArrayLike,
    normal_force: npt.ArrayLike,
    material: ContactMaterial,
    regularisation_velocity: float = FRICTION_REGULARISATION_VELOCITY,
) -> np.ndarray:
    """Regularised Coulomb-Stribeck friction f_t = −μ(|v_t|) f_n tanh(|v_t|/v_ε) v_t/|v_t|.

    The reference of the compiled hot path (:func:`hrsm.contact.kernel.contact_forces`),
    which runs the same operations on scalars.

    Args:
        tangential_velocity: Slip velocity v_t of the body the force acts on relative to the
            other body, in [m/s], shape (3,) or (n_pairs, 3), world frame.
        normal_force: f_n in [N], ≥ 0, scalar or shape (n_pairs,).
        material: Friction parameters (Table 3).
        regularisation_velocity: v_ε in [m/s], > 0.

    Returns:
        f_t in [N], opposing v_t, shape (n_pairs, 3) (or (3,) for a (3,) input). Continuous
        and odd in v_t, |f_t| ≤ μs f_n, and → μd f_n for |v_t| ≫ v_s.

    Raises:
        InvalidParameterError: Non-finite inputs, negative normal forces, or v_ε ≤ 0.
    """
    v_eps = positive("regularisation_velocity", regularisation_velocity)
    velocity = np.asarray(tangential_velocity, dtype=float)
    single = velocity.ndim == 1
    velocity = np.atleast_2d(velocity)
    if velocity.ndim != 2 or velocity.shape[1] != 3:
        raise InvalidParameterError(
            "tangential_velocity", velocity.shape, "shape (3,) or (n_pairs, 3)"
        )
    if not np.isfinite(velocity).all():
        raise InvalidParameterError("tangential_velocity", velocity.tolist(), "finite numbers")
    f_n = np.asarray(normal_force, dtype=float)
    if not np.isfinite(f_n).all() or (f_n < 0.0).any():
        raise InvalidParameterError("normal_force", f_n.tolist(), "finite numbers >= 0 [N]")
    f_n = np.broadcast_to(f_n, velocity.shape[:1])
    speed = np.sqrt(np.einsum("ij,ij->i", velocity, velocity))
    # f_t = -mu f_n tanh(x) v_t / |v_t| with x = |v_t| / v_eps; at v_t = 0 the guarded
    # division gives tanh(0) / tiny = 0 times v_t = 0, the continuous limit
    direction_scale = np.tanh(speed / v_eps) / np.maximum(speed, _TINY)
    force = (-_stribeck_coefficient(speed, material) * f_n * direction_scale)[:, np.newaxis]
    force = force * velocity
    return force[0] if single else force
