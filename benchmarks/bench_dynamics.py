"""Dynamics: ABA, CRBA, RNEA and all-link Jacobians, Pinocchio against the Kane reference."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from benchmarks.timing import time_call
from hrsm import kane
from hrsm.model import Robot
from hrsm.params import BaseMotion, chain_arm, paper_arm


def _pinocchio_cases(robot: Robot, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> dict:
    model, data = robot.model, robot.data
    frames = robot.link_frame_ids

    def jacobians() -> None:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for frame in frames:
            pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)

    return {
        "aba": lambda: pin.aba(model, data, q, v, tau),
        "crba": lambda: pin.crba(model, data, q),
        "rnea": lambda: pin.rnea(model, data, q, v, np.zeros_like(v)),
        "jacobians": jacobians,
    }


def _kane_cases(chain: kane.KaneChain, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> dict:
    com = [chain.body_com(body) for body in range(chain.n_joints + 1)]

    def jacobians() -> None:
        for body in range(1, chain.n_joints + 1):
            kane.partial_velocities(chain, q, body, com[body])
            kane.partial_angular_velocities(chain, q, body)

    return {
        "aba": lambda: kane.forward_dynamics(chain, q, v, tau),
        "crba": lambda: kane.mass_matrix(chain, q),
        "rnea": lambda: kane.bias_forces(chain, q, v),
        "jacobians": jacobians,
    }


def run(quick: bool = False) -> dict[str, Any]:
    """Time both implementations at N = 24 (and Pinocchio alone on longer chains).

    Returns:
        ``{"n24": {algorithm: {"pinocchio": timing, "kane": timing, "speedup": ratio}},
        "scaling": {...}}`` with timings in microseconds.
    """
    repeats = 5 if quick else 9
    rng = np.random.default_rng(0)
    robot = Robot.from_params(paper_arm(2), BaseMotion.ATTITUDE)
    chain = kane.KaneChain.from_arm(paper_arm(2), BaseMotion.ATTITUDE)
    q = robot.random_configuration(rng)
    v = rng.standard_normal(robot.nv)
    tau = rng.standard_normal(robot.nv)
    pinocchio_cases = _pinocchio_cases(robot, q, v, tau)
    kane_cases = _kane_cases(chain, q, v, tau)
    n24: dict[str, Any] = {}
    for name, function in pinocchio_cases.items():
        fast = time_call(function, repeats=repeats)
        slow = time_call(kane_cases[name], repeats=repeats, number=1 if quick else None, warmup=1)
        n24[name] = {
            "pinocchio": fast,
            "kane": slow,
            "speedup": slow["median_us"] / fast["median_us"],
        }
    scaling: dict[str, Any] = {}
    sizes = (12, 24, 48) if quick else (12, 24, 48, 96, 192)
    for n in sizes:
        chain_robot = Robot.from_params(chain_arm(n), BaseMotion.ATTITUDE)
        qn = chain_robot.random_configuration(rng)
        vn = rng.standard_normal(chain_robot.nv)
        cases = _pinocchio_cases(chain_robot, qn, vn, rng.standard_normal(chain_robot.nv))
        scaling[str(n)] = {name: time_call(f, repeats=repeats) for name, f in cases.items()}
    exponents = {}
    for name in pinocchio_cases:
        x = np.log([float(n) for n in sizes])
        y = np.log([scaling[str(n)][name]["median_us"] for n in sizes])
        exponents[name] = float(np.polyfit(x, y, 1)[0])
    return {"n24": n24, "scaling": scaling, "scaling_exponent": exponents}


def table(result: dict[str, Any]) -> list[str]:
    """Markdown rows of the N = 24 comparison and the fitted exponents."""
    rows = [
        "| algorithm (N = 24, attitude base) | Pinocchio median [µs] (min–max) "
        "| Kane median [µs] | speed-up |",
        "| --- | --- | --- | --- |",
    ]
    for name, entry in result["n24"].items():
        fast, slow = entry["pinocchio"], entry["kane"]
        rows.append(
            f"| {name} | {fast['median_us']:.2f} ({fast['min_us']:.2f}–{fast['max_us']:.2f}) "
            f"| {slow['median_us']:.0f} | {entry['speedup']:.0f}× |"
        )
    rows.append("")
    rows.append(
        "Pinocchio cost ~ N^k over N = "
        + ", ".join(result["scaling"].keys())
        + ": "
        + ", ".join(f"{k} k = {v:.2f}" for k, v in result["scaling_exponent"].items())
    )
    return rows
