"""Constraint projections and the dynamically consistent pseudo-inverse (eqs. 22, 32, 37, 52-54).

For a Pfaffian constraint A q̇ = 0 (A of shape (k, n)) and a mass matrix M (n, n, SPD):

    P = I − Aᵀ (A M⁻¹ Aᵀ)⁻¹ A M⁻¹                                    (eqs. 22, 32)

P acts on **torques**: ``P τ`` is the part of τ that produces no acceleration across the
constraint (A M⁻¹ P = 0) and ``(I − P) τ = Aᵀ λ`` the part that only pushes along it. The
exact identities, for any SPD M and any A of full row rank, are

    P² = P,   P Aᵀ = 0,   A M⁻¹ P = 0,   P M = M Pᵀ (P M is symmetric).

The dynamically consistent pseudo-inverse (eq. 37) is J^# = M⁻¹ Jᵀ (J M⁻¹ Jᵀ)⁻¹, and its
torque null-space projector I − Jᵀ (J^#)ᵀ is P with A = J.

Numerics: M is never inverted. M⁻¹Aᵀ comes from a Cholesky factorisation M = L Lᵀ, as
L⁻ᵀ (L⁻¹ Aᵀ) with the inverse of the triangular factor, which
:class:`~hrsm.control.mass.MassSolver` keeps: a controller factorises M once per control
period and shares it among all its projectors and pseudo-inverses. The compiled calls are
:mod:`hrsm.control.projection_kernel`'s (from L⁻¹); their numpy forms, with P formed, are
``tests/reference/projection.py``.

The small k×k matrix S = A M⁻¹ Aᵀ is inverted through its eigen-decomposition with
**variable damping** (Nakamura & Hanafusa 1986): with λ_min, λ_max the extreme eigenvalues
of S and ε = ``damping_threshold`` · λ_max,

    S⁺ = U diag(λ_i / (λ_i² + ρ²)) Uᵀ,   ρ² = ε² (1 − (λ_min/ε)²) if λ_min < ε, else 0.

So a well-conditioned S (λ_min/λ_max ≥ 1e-6 by default) is inverted exactly, and a
rank-deficient A (a zero row, two parallel rows) gives a bounded, continuous result instead
of an exception: the lost directions are simply not constrained. An all-zero A gives P = I.
"""

__all__ = ["DEFAULT_DAMPING_THRESHOLD"]

#: Relative eigenvalue of A M⁻¹ Aᵀ below which damping starts (see the module docstring).
DEFAULT_DAMPING_THRESHOLD = 1e-6
