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

The law is computed by :func:`hrsm.contact.kernel.contact_forces` (the per-pair K, Cr and n
in its law table); its vectorised numpy form is ``tests/reference/contact.py``.
"""

from __future__ import annotations

__all__ = ["IMPACT_SPEED_FLOOR"]

#: Floor on the stored impact speed δ̇⁽⁻⁾ in [m/s]. Chosen 1 cm/s: ten times below the slowest
#: impact of the restitution test (5 cm/s) and the Stribeck velocity (0.1 m/s), and large
#: enough that χ δ̇ stays comparable to K for the slow approaches of a wrapping arm.
IMPACT_SPEED_FLOOR = 1e-2
