"""Coulomb-Stribeck friction, regularised at zero slip (paper §3.2, Table 3).

    μ(v) = μd + (μs − μd) exp(−(|v| / v_s)^δs)
    f_t = −μ(|v_t|) f_n tanh(|v_t| / v_ε) v_t / |v_t|

The tanh factor makes the force a continuous (and smooth) function of the slip velocity v_t,
zero at v_t = 0 and within 0.1 % of the Coulomb-Stribeck value above 4 v_ε. Below v_ε the
contact behaves as a stiff viscous damper of coefficient μs f_n / v_ε, which is how
"sticking" is represented: |v_t| < v_ε is reported as sticking.

The law is computed by :func:`hrsm.contact.kernel.contact_forces` (the per-pair μd, μs, v_s
and δs in its law table); its vectorised numpy form is ``tests/reference/contact.py``.
"""

from __future__ import annotations

__all__ = ["FRICTION_REGULARISATION_VELOCITY"]

#: Regularisation velocity v_ε in [m/s]. Chosen 1 cm/s: a tenth of the Stribeck velocity
#: (0.1 m/s, Table 3), so the static peak μs is still reached (μ f_n tanh = 0.96 μs f_n at
#: 2 v_ε), while the sticking damper μs f_n / v_ε (400 N s/m at 10 N) keeps an explicit RK4
#: step of 1 ms stable on a 2 kg link.
FRICTION_REGULARISATION_VELOCITY = 1e-2
