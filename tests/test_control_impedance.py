"""Joint admittance (eqs. 11-14) and the segmented hybrid impedance (eqs. 21-25)."""

from __future__ import annotations

import numpy as np
import pytest

from hrsm.control import Reference
from hrsm.errors import InvalidParameterError
from tests.reference.hybrid import contact_wrench
from tests.reference.impedance import JointAdmittance, SegmentedImpedance
from tests.reference.projection import constraint_projector


def _spd(rng: np.random.Generator, n: int, scale: float = 1.0) -> np.ndarray:
    B = rng.standard_normal((n, n))
    return scale * (B @ B.T / n + np.eye(n))


def test_admittance_reaches_the_closed_form_steady_state(rng: np.random.Generator) -> None:
    n, indices = 6, [1, 2, 4]
    K = _spd(rng, 3, 50.0)
    admittance = JointAdmittance(inertia=1.0, damping=30.0, stiffness=K, n=n, indices=indices)
    force = rng.standard_normal(n)
    admittance.activate()
    for _ in range(20000):
        correction = admittance.step(force, 1e-3)
    expected = np.linalg.solve(K, force[indices])
    assert np.allclose(correction.position[indices], expected, atol=1e-8), (
        f"Δq = {correction.position[indices]} ≠ K_A⁻¹ F = {expected}"
    )
    assert np.allclose(admittance.steady_state(force), expected)
    others = np.setdiff1d(np.arange(n), indices)
    assert np.all(correction.position[others] == 0.0), "correction leaked off its joints"
    assert np.abs(correction.rate).max() < 1e-8, "Δq̇ did not settle"
    corrected = admittance.corrected(Reference(np.ones(n), np.zeros(n), np.zeros(n)))
    assert np.allclose(corrected.position, 1.0 + correction.position), "q_A ≠ Δq + q_d (eq. 14)"


def test_admittance_is_inert_until_activated_and_reset_clears() -> None:
    admittance = JointAdmittance(2.0, 10.0, 40.0, n=3)
    force = np.array([1.0, -2.0, 0.5])
    assert np.all(admittance.step(force, 1e-3).position == 0.0), "inactive admittance moved"
    admittance.activate()
    assert np.any(admittance.step(force, 1e-3).acceleration != 0.0)
    admittance.reset()
    assert not admittance.active
    assert all(np.all(x == 0.0) for x in admittance.correction()), "reset left a correction"


def _contact(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    M = _spd(rng, n, 3.0)
    J = rng.standard_normal((6, n))
    normal = rng.standard_normal(3)
    return M, J, normal / np.linalg.norm(normal)


def test_segmented_impedance_stays_zero_when_the_force_is_tracked(
    rng: np.random.Generator,
) -> None:
    n = 10
    M, J, normal = _contact(rng, n)
    P = constraint_projector(M, normal @ J[:3])
    impedance = SegmentedImpedance(100.0, 2000.0, n, indices=range(3, 10))
    impedance.activate()
    tau = J.T @ contact_wrench(normal, 10.0)
    for _ in range(1000):
        correction = impedance.step(P, tau, tau, 1e-3)
    size = max(np.abs(c).max() for c in correction)
    assert size < 1e-12, f"F_ext = F_d gave a correction of {size:.3g} (eq. 24 should be zero)"


def test_segmented_impedance_yields_to_a_force_error(rng: np.random.Generator) -> None:
    n = 8
    M, J, normal = _contact(rng, n)
    A = normal @ J[:3]
    P = constraint_projector(M, A)
    indices = np.arange(2, 8)
    impedance = SegmentedImpedance(100.0, 2000.0, n, indices=indices)
    impedance.activate()
    tau_d = J.T @ contact_wrench(normal, 10.0)
    tau_ext = J.T @ contact_wrench(normal, 4.0)
    for _ in range(3000):
        correction = impedance.step(P, tau_d, tau_ext, 1e-3)
    expected_rate = A[indices] * 6.0 / 2000.0  # Δq̇ → B⁻¹ Aᵀ (f_d − f_ext) on the joints
    assert np.allclose(correction.rate[indices], expected_rate, rtol=1e-6, atol=1e-12), (
        "the steady correction rate is not B_H,d⁻¹ (I − P) Jᵀ (F_d − F_ext)"
    )
    assert np.allclose(impedance.force_error, A[indices] * 6.0)


def test_impedance_rejects_bad_sizes_and_gains() -> None:
    with pytest.raises(InvalidParameterError, match="indices"):
        SegmentedImpedance(100.0, 2000.0, 5, indices=[0, 5])
    with pytest.raises(InvalidParameterError, match=r"impedance\.inertia"):
        SegmentedImpedance(np.ones(3), 2000.0, 5, indices=[0, 1])
    with pytest.raises(InvalidParameterError, match=r"impedance\.damping"):
        SegmentedImpedance(100.0, -1.0, 5)
    with pytest.raises(InvalidParameterError, match=r"admittance\.stiffness"):
        JointAdmittance(1.0, 1.0, np.array([[1.0, 2.0], [2.0, 1.0]]), n=2)
    with pytest.raises(InvalidParameterError, match=r"admittance\.inertia"):
        JointAdmittance(np.array([[1.0, 0.5], [0.0, 1.0]]), 1.0, 1.0, n=2)
    impedance = SegmentedImpedance(1.0, 1.0, 3)
    with pytest.raises(InvalidParameterError, match="P"):
        impedance.step(np.eye(2), np.zeros(3), np.zeros(3), 1e-3)
    with pytest.raises(InvalidParameterError, match="dt"):
        impedance.step(np.eye(3), np.zeros(3), np.zeros(3), -1.0)


def test_advance_is_step_without_the_returned_correction(rng: np.random.Generator) -> None:
    n, indices = 8, [2, 3, 4, 6]
    stepped = SegmentedImpedance(400.0, 5000.0, n, indices)
    advanced = SegmentedImpedance(400.0, 5000.0, n, indices)
    for impedance in (stepped, advanced):
        impedance.activate()
    M = _spd(rng, n)
    A = rng.standard_normal((1, n))
    P = constraint_projector(M, A)
    for _ in range(5):
        tau_d, tau_ext = A[0] * 10.0, A[0] * rng.uniform(5.0, 15.0)
        correction = stepped.step(P, tau_d, tau_ext, 1e-3)
        advanced.advance(P, tau_d, tau_ext, 1e-3)
        for a, b in zip(stepped.state, advanced.state, strict=True):
            assert np.array_equal(a, b)
    assert np.array_equal(advanced.correction().position, correction.position)
    reference = Reference(rng.standard_normal(n), rng.standard_normal(n), rng.standard_normal(n))
    corrected = advanced.corrected(reference)
    full = advanced.correction()
    for got, base, delta in zip(corrected, reference, full, strict=True):
        assert np.allclose(got, base + delta, rtol=0.0, atol=0.0), "q_d + Δq (eqs. 14, 25)"


def test_non_diagonal_inertia_is_solved(rng: np.random.Generator) -> None:
    inertia = _spd(rng, 3, 50.0)
    impedance = SegmentedImpedance(inertia, 100.0, 3)
    impedance.activate()
    force = rng.standard_normal(3)
    impedance.step(np.zeros((3, 3)), force, np.zeros(3), 1e-3)
    assert np.allclose(impedance.correction().acceleration, np.linalg.solve(inertia, force))


def test_segmented_impedance_step_response_is_first_order_per_joint(
    rng: np.random.Generator,
) -> None:
    """Eq. (23) alone: a step ΔF gives Δq̇_i = (Jᵀ ΔF)_i / B_i (1 − e^(−t B_i / M_i)).

    The force error acts along the constraint normal, so (I − P) Jᵀ F_d = Jᵀ F_d with the real
    projector of a random segment; diagonal gains differ per joint, so each joint has its own
    time constant M_i / B_i. The integrator's error at dt = 1e-4 s is O(dt B / M) ≈ 0.2 %.
    """
    n = 10
    M_arm, J, normal = _contact(rng, n)
    A = normal @ J[:3]
    P = constraint_projector(M_arm, A)
    indices = np.arange(3, 10)
    inertia = np.array([50.0, 100.0, 100.0, 200.0, 80.0, 150.0, 100.0])
    damping = np.array([1000.0, 2000.0, 500.0, 4000.0, 2000.0, 1500.0, 3000.0])
    impedance = SegmentedImpedance(inertia, damping, n, indices=indices)
    impedance.activate()
    f_desired, f_measured = 10.0, 7.0  # a step of ΔF = 3 N along n̂ at t = 0
    tau_d = J.T @ contact_wrench(normal, f_desired)
    tau_ext = J.T @ contact_wrench(normal, f_measured)
    delta_tau = J.T @ contact_wrench(normal, f_desired - f_measured)
    dt, steps = 1e-4, 15000  # 1.5 s: 7.5 of the slowest time constants (0.2 s)
    rates = np.empty((steps, indices.size))
    positions = np.empty((steps, indices.size))
    for k in range(steps):
        correction = impedance.step(P, tau_d, tau_ext, dt)
        rates[k] = correction.rate[indices]
        positions[k] = correction.position[indices]
    terminal = delta_tau[indices] / damping
    time_constant = inertia / damping
    t = dt * np.arange(1, steps + 1)[:, None]
    expected_rate = terminal * (1.0 - np.exp(-t / time_constant))
    expected_position = terminal * (t - time_constant * (1.0 - np.exp(-t / time_constant)))
    scale = np.abs(terminal)
    assert np.all(np.abs(rates - expected_rate) <= 5e-3 * scale), (
        "Δq̇(t) is not (Jᵀ ΔF)/B_H,d (1 − exp(−t B_H,d/M_H,d)) per joint"
    )
    assert np.allclose(rates[-1], terminal, rtol=1e-3), "terminal rate ≠ (Jᵀ ΔF)/B_H,d"
    assert np.all(np.abs(positions - expected_position) <= 5e-3 * scale * t[-1]), (
        "Δq(t) is not the integral of the first-order rate"
    )
    # the time constant read from the response: the first time the rate passes 1 − 1/e
    crossed = np.argmax(rates / terminal >= 1.0 - np.exp(-1.0), axis=0)
    measured_constant = dt * (crossed + 1)
    assert np.allclose(measured_constant, time_constant, atol=2 * dt), (
        f"time constants {measured_constant} ≠ M_H,d/B_H,d = {time_constant}"
    )
    others = np.setdiff1d(np.arange(n), indices)
    assert np.all(correction.rate[others] == 0.0), "the correction leaked off its joints"
