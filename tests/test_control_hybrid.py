"""The PI force law and the segmented hybrid motion/force law (eqs. 26-34)."""

from __future__ import annotations

import numpy as np
import pytest

from hrsm.control import ForceGains, PositionGains, Reference
from hrsm.errors import InvalidParameterError
from tests.reference.hybrid import ContactTask, ForceLaw, SegmentHybridLaw
from tests.reference.impedance import SegmentedImpedance
from tests.reference.projection import constraint_projector


def _spring_run(gains: ForceGains, desired: float, duration: float) -> tuple[np.ndarray, float]:
    """A 1-DoF mass on a unilateral spring, pushed by the force law at 1 kHz (ZOH)."""
    mass, stiffness = 2.0, 1000.0
    law = ForceLaw(gains)
    J = np.zeros((6, 1))
    J[0, 0] = 1.0
    direction = np.array([1.0, 0.0, 0.0])
    x, xd = 0.0, 0.0
    dt_control, substeps = 1e-3, 10
    h = dt_control / substeps
    forces = []
    largest_integral = 0.0
    for _ in range(round(duration / dt_control)):
        measured = stiffness * max(x, 0.0)
        forces.append(measured)
        velocity = np.array([xd, 0.0, 0.0, 0.0, 0.0, 0.0])
        tau = law.compute(J, direction, desired, measured, velocity, dt_control).torque[0]
        largest_integral = max(largest_integral, abs(law.integral))
        for _ in range(substeps):
            xd += h * (tau - stiffness * max(x, 0.0)) / mass
            x += h * xd
    return np.asarray(forces), largest_integral


def test_pi_force_law_converges_on_a_spring() -> None:
    gains = ForceGains()  # K_fp = 15, K_fi = 7, K_damp = 10 (paper §6)
    forces, largest_integral = _spring_run(gains, desired=10.0, duration=30.0)
    final = forces[-2000:]
    assert np.abs(final - 10.0).max() < 0.05, f"F_ext settles at {final.mean():.4f} N, not 10 N"
    assert largest_integral <= gains.integral_limit + 1e-12, "the integral left its clamp"


def test_integral_is_clamped_in_free_flight() -> None:
    gains = ForceGains(integral_force_limit=14.0)
    law = ForceLaw(gains)
    J = np.eye(6)[:, :1]
    for _ in range(5000):  # no contact: F_e = F_d for 5 s
        law.compute(J, np.array([1.0, 0, 0]), 10.0, 0.0, np.zeros(6), 1e-3)
    assert law.integral == pytest.approx(2.0), "∫F_e not clamped at 14 N / K_fi = 2 N s"
    law.reset()
    assert law.integral == 0.0


def _segment(rng: np.random.Generator, n: int) -> tuple[np.ndarray, ContactTask, Reference]:
    B = rng.standard_normal((n, n))
    M = B @ B.T / n + np.eye(n)
    direction = rng.standard_normal(3)
    direction /= np.linalg.norm(direction)
    contact = ContactTask(rng.standard_normal((6, n)), direction, 10.0, 4.0, np.zeros(6))
    reference = Reference(rng.standard_normal(n), rng.standard_normal(n), rng.standard_normal(n))
    return M, contact, reference


def test_segment_law_splits_motion_and_force(rng: np.random.Generator) -> None:
    n = 7
    M, contact, reference = _segment(rng, n)
    law = SegmentHybridLaw(n, PositionGains(10.0, 16.0), ForceGains(), bias_compensation=False)
    q, v = rng.standard_normal(n), rng.standard_normal(n)
    out = law.compute(M, q, v, reference, 1e-3, None, contact)
    expected_position = M @ (
        reference.acceleration + 10.0 * (reference.position - q) + 16.0 * (reference.rate - v)
    )
    assert np.allclose(out.tau_position, expected_position), "τ_position ≠ eq. (31)"
    P = constraint_projector(M, contact.direction @ contact.jacobian[:3])
    assert np.allclose(out.projector, P)
    assert np.allclose(out.torque, P @ out.tau_position + (np.eye(n) - P) @ out.tau_force)
    magnitude = 10.0 + 15.0 * 6.0 + 7.0 * 6.0 * 1e-3
    expected_force = contact.jacobian.T @ np.concatenate([magnitude * contact.direction, [0] * 3])
    assert np.allclose(out.tau_force, expected_force), "τ_force ≠ eq. (30)"
    pure = SegmentHybridLaw(n, PositionGains(10.0, 16.0), bias_compensation=False)
    alone = pure.compute(M, q, v, reference, 1e-3)
    assert np.allclose(alone.torque, expected_position), "no contact task must give P = I"


def test_first_contact_switches_to_the_corrected_reference(rng: np.random.Generator) -> None:
    n = 6
    M, contact, reference = _segment(rng, n)
    impedance = SegmentedImpedance(100.0, 2000.0, n, indices=[2, 3, 4, 5])
    law = SegmentHybridLaw(n, force=ForceGains(), impedance=impedance, bias_compensation=False)
    q, v = np.zeros(n), np.zeros(n)
    before = law.compute(M, q, v, reference, 1e-3, None, contact)
    assert before.reference is reference, "eq. (33) must use the planned reference"
    assert not impedance.active
    law.activate()
    for _ in range(5):
        after = law.compute(M, q, v, reference, 1e-3, None, contact)
    correction = impedance.correction()
    assert np.any(correction.rate != 0.0), "the impedance did not integrate after contact"
    assert np.allclose(after.reference.rate, reference.rate + correction.rate), "q̇_H ≠ eq. (25)"
    assert np.allclose(after.reference.position, reference.position), "eq. (34) keeps q_d"
    law.reset()
    assert not law.contact_active and not impedance.active


def test_segment_law_rejects_bad_configuration() -> None:
    with pytest.raises(InvalidParameterError, match=r"position\.kp"):
        SegmentHybridLaw(3, PositionGains(kp=(1.0, 2.0)))
    with pytest.raises(InvalidParameterError, match="impedance"):
        SegmentHybridLaw(3, impedance=SegmentedImpedance(1.0, 1.0, 3))
    with pytest.raises(InvalidParameterError, match=r"impedance\.n"):
        SegmentHybridLaw(3, force=ForceGains(), impedance=SegmentedImpedance(1.0, 1.0, 4))
    law = SegmentHybridLaw(2, force=ForceGains())
    bad = ContactTask(np.zeros((6, 3)), np.array([1.0, 0, 0]), 1.0, 0.0, np.zeros(6))
    with pytest.raises(InvalidParameterError, match=r"contact\.jacobian"):
        law.compute(
            np.eye(2), np.zeros(2), np.zeros(2), Reference(*[np.zeros(2)] * 3), 0.0, None, bad
        )
