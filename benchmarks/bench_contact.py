"""Contact evaluation cost: the 24-link arm of scenario 1 wrapped on a fixed truss.

Joints 6-14 bent 0.35 rad each around a vertical cylinder (radius 0.5 m) pressed 2 mm into
link 10: 277 collision pairs (24 link-truss, 253 link-link), 3 touching. Compared, per
evaluation (medians of repeated timings after a warm-up, ``time.perf_counter``):

    * ``ContactModel.evaluate``: kinematics, the compiled narrow phase (closed form of eq. (8)
      on every pair after a bounding-sphere test), detection, Flores + Stribeck forces,
      generalised force (the simulator's hot path); also with the arm straight (no contact)
      and on the simulation benchmark's 0.25 m truss (5 touching pairs,
      ``benchmarks.bench_simulation.wrapped_world``), there also with coal's narrow phase
      (broad phase and one coal distance per candidate, ``narrow_phase="coal"``);
    * ``generalized_contact_force`` (``tests/reference/contact.py``), the per-contact
      Jacobian loop that evaluate's τ_c replaces, on the 3 contacts;
    * ``ContactGeometry`` alone: kinematics, broad phase, exact distances of the candidates;
    * the compiled step's kinematics (``kernel.placements`` and ``kernel.joint_jacobian``)
      against ``pin.computeJointJacobians`` with ``data.oMi`` read into the kernel's arrays;
    * ``pin.computeDistances`` on all pairs (C++ only, no read-back);
    * the same plus reading every ``distanceResults`` entry back into Python;
    * a Python loop of ``coal.distance`` over all pairs.

Also the vectorised numpy eq. (8) (``capsule_capsule_distance``) over every non-adjacent pair
of a random N-link chain, N = 12..192.

Run ``python -m benchmarks.bench_contact [--quick] [--json PATH]``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from benchmarks.bench_simulation import wrapped_world
from benchmarks.timing import time_call
from hrsm.contact import ContactGeometry, ContactModel, capsule_capsule_distance, kernel
from hrsm.jit import as_struct
from hrsm.model.robot import Robot
from hrsm.model.world import Cylinder, World
from hrsm.params import chain_arm
from tests.reference.contact import generalized_contact_force

LINK_RADIUS = 0.05


def build_scene(robot: Robot | None = None) -> tuple[World, np.ndarray, np.ndarray]:
    """The arm with joints 6-14 bent 0.35 rad around a truss pressed 2 mm into link 10.

    Args:
        robot: The arm (at least 15 links, joints 6-14 about parallel axes); scenario 1's
            by default.

    Returns:
        The world, its configuration and a small random velocity (seeded).
    """
    robot = Robot.paper(1) if robot is None else robot
    angles = np.zeros(robot.n_links)
    angles[5:14] = 0.35
    q = robot.configuration(angles)
    pin.forwardKinematics(robot.model, robot.data, q)
    joints = [robot.model.getJointId(f"joint_{j}") for j in range(1, robot.n_links + 1)]
    points = np.array([robot.data.oMi[j].translation for j in joints])
    link = 10
    chord = points[link] - points[link - 1]
    chord /= np.linalg.norm(chord)
    plane = np.cross(points[link - 1] - points[link - 2], points[link + 1] - points[link])
    plane /= np.linalg.norm(plane)
    middle = 0.5 * (points[link - 1] + points[link])
    inward = 0.5 * (points[link - 2] + points[link + 1]) - middle
    inward -= (inward @ chord) * chord + (inward @ plane) * plane
    inward /= np.linalg.norm(inward)
    radius, depth = 0.5, 2e-3
    centre = middle + inward * (radius + LINK_RADIUS - depth)
    world = World(robot, [Cylinder("truss", radius, 2.0, tuple(centre), tuple(plane))])
    v = np.random.default_rng(0).normal(scale=0.01, size=world.nv)
    return world, world.initial_configuration(q), v


def _coal_loop(world: World, geometry_data: pin.GeometryData, q: np.ndarray) -> Callable[[], float]:
    """A Python loop of coal.distance over every pair, placements from Pinocchio."""
    geometry_model = world.geometry_model
    shapes = [obj.geometry for obj in geometry_model.geometryObjects]
    pairs = [(int(p.first), int(p.second)) for p in geometry_model.collisionPairs]
    request = coal.DistanceRequest()
    result = coal.DistanceResult()
    data = world.model.createData()

    def evaluate() -> float:
        pin.updateGeometryPlacements(world.model, data, geometry_model, geometry_data, q)
        placements = [coal.Transform3s(m.rotation, m.translation) for m in geometry_data.oMg]
        smallest = np.inf
        for first, second in pairs:
            result.clear()
            distance = coal.distance(
                shapes[first],
                placements[first],
                shapes[second],
                placements[second],
                request,
                result,
            )
            smallest = min(smallest, distance)
        return smallest

    return evaluate


def _chain_segments(n_links: int, rng: np.random.Generator) -> np.ndarray:
    """A random n-link polyline of 0.2 m links bending up to 0.5 rad per joint, (n+1, 3)."""
    points = np.zeros((n_links + 1, 3))
    direction = np.array([0.0, 1.0, 0.0])
    for j in range(n_links):
        turn = pin.exp3(rng.uniform(-0.5, 0.5, 3))
        direction = turn @ direction
        points[j + 1] = points[j] + 0.2 * direction
    return points


def run(quick: bool = False) -> dict[str, Any]:
    """Run the benchmark and return its results (timings in µs per evaluation).

    Args:
        quick: Fewer repeats and sizes (for smoke tests).

    Returns:
        ``{"scene": {...}, "timings": {case: timing}, "scaling": {N: {case: timing}},
        "scaling_exponent": {case: k}, "segment_distance_numpy": {N: timing + n_pairs}}``,
        each timing a :class:`benchmarks.timing.Timing` (median, min, max in µs).
    """
    repeats = 5 if quick else 9
    world, q, v = build_scene()
    model = ContactModel(world)
    geometry = ContactGeometry(world)
    evaluation = model.evaluate(q, v)
    geometry.update(q)
    scene = {
        "n_links": world.n_links,
        "n_pairs": len(world.geometry_model.collisionPairs),
        "n_candidates": len(geometry.candidate_pair_indices()),
        "n_nearby": len(evaluation.nearby),
        "n_contacts": len(evaluation.contacts),
        "contact_links": [c.link for c in evaluation.contacts],
    }
    reference = ContactGeometry(world)
    straight = world.initial_configuration(world.robot.neutral())
    free = model.evaluate(straight, v)
    scene["n_contacts_straight"] = len(free.contacts)
    five_world, five_q = wrapped_world()
    five_model = ContactModel(five_world)
    five_coal = ContactModel(five_world, narrow_phase="coal")
    five_v = np.random.default_rng(0).normal(scale=0.01, size=five_world.nv)
    scene["n_contacts_five"] = len(five_model.evaluate(five_q, five_v).contacts)

    def geometry_only() -> object:
        geometry.update(q, v)
        return geometry.nearby_pairs()

    def compute_distances() -> None:
        pin.computeDistances(
            reference.model, reference.data, reference.geometry_model, reference.geometry_data, q
        )

    def compute_distances_read_back() -> list[float]:
        compute_distances()
        return [result.min_distance for result in reference.geometry_data.distanceResults]

    def jacobian_loop() -> object:
        return generalized_contact_force(
            geometry.model,
            geometry.data,
            evaluation.contacts,
            evaluation.forces_world,
            world.object_joint_id,
        )

    # the stage's kinematics: contact_step's own placements and data.J against Pinocchio's
    params, work = as_struct(five_model.params), as_struct(five_model.work)
    five_data = five_world.model.createData()

    def compiled_kinematics() -> None:
        kernel.placements(params, work, five_q)
        kernel.joint_jacobian(params, work)

    rotation, translation = five_model.work.rotation, five_model.work.translation

    def pinocchio_kinematics() -> None:
        pin.computeJointJacobians(five_world.model, five_data, five_q)
        for joint, placement in enumerate(five_data.oMi):  # into the kernel's arrays
            rotation[joint] = placement.rotation
            translation[joint] = placement.translation

    geometry.update(q, v)
    loop = _coal_loop(world, pin.GeometryData(world.geometry_model), q)
    timings = {
        "contact_model_evaluate": time_call(lambda: model.evaluate(q, v), repeats=repeats),
        "contact_model_evaluate_no_contact": time_call(
            lambda: model.evaluate(straight, v), repeats=repeats
        ),
        "contact_model_evaluate_5_contacts": time_call(
            lambda: five_model.evaluate(five_q, five_v), repeats=repeats
        ),
        "contact_model_evaluate_5_contacts_coal_narrow_phase": time_call(
            lambda: five_coal.evaluate(five_q, five_v), repeats=repeats
        ),
        "generalized_contact_force_loop": time_call(jacobian_loop, repeats=repeats),
        "compiled_placements_and_jacobian": time_call(compiled_kinematics, repeats=repeats),
        "pin_joint_jacobians_and_placements_read_back": time_call(
            pinocchio_kinematics, repeats=repeats
        ),
        "contact_geometry_nearby_pairs": time_call(geometry_only, repeats=repeats),
        "pin_compute_distances": time_call(compute_distances, repeats=repeats),
        "pin_compute_distances_read_back": time_call(compute_distances_read_back, repeats=repeats),
        "python_coal_distance_loop": time_call(loop, repeats=repeats),
    }
    sizes = (12, 24, 48) if quick else (12, 24, 48, 96, 192)
    scaling: dict[str, Any] = {}
    rng = np.random.default_rng(1)
    numpy_eq8: dict[str, Any] = {}
    for n_links in sizes:
        # contact evaluation on an n-link planar chain bent around the same truss
        chain_world, chain_q, chain_v = build_scene(Robot.from_params(chain_arm(n_links, "z")))
        chain_model = ContactModel(chain_world)
        scaling[str(n_links)] = {
            "n_pairs": len(chain_world.geometry_model.collisionPairs),
            "n_contacts": len(chain_model.evaluate(chain_q, chain_v).contacts),
            "contact_model_evaluate": time_call(
                lambda m=chain_model, x=chain_q, y=chain_v: m.evaluate(x, y), repeats=repeats
            ),
        }
        # the closed form over every non-adjacent pair of a random chain
        points = _chain_segments(n_links, rng)
        first, second = np.triu_indices(n_links, k=2)
        a1, a2 = points[first], points[first + 1]
        b1, b2 = points[second], points[second + 1]
        timing = time_call(
            lambda a1=a1, a2=a2, b1=b1, b2=b2: capsule_capsule_distance(
                a1, a2, LINK_RADIUS, b1, b2, LINK_RADIUS
            ),
            repeats=repeats,
        )
        numpy_eq8[str(n_links)] = {"n_pairs": len(first), **timing}
    x = np.log([float(n) for n in sizes])
    exponents = {
        "contact_model_evaluate": float(
            np.polyfit(
                x,
                np.log([scaling[str(n)]["contact_model_evaluate"]["median_us"] for n in sizes]),
                1,
            )[0]
        ),
        "numpy_eq8": float(
            np.polyfit(x, np.log([numpy_eq8[str(n)]["median_us"] for n in sizes]), 1)[0]
        ),
    }
    return {
        "scene": scene,
        "timings": timings,
        "scaling": scaling,
        "scaling_exponent": exponents,
        "segment_distance_numpy": numpy_eq8,
    }


def table(result: dict[str, Any]) -> list[str]:
    """Markdown rows: the N = 24 comparison, the scaling study and eq. (8) in numpy."""
    scene = result["scene"]
    rows = [
        f"Scenario 1's {scene['n_links']}-link arm wrapped on a truss: {scene['n_pairs']} pairs, "
        f"{scene['n_candidates']} broad-phase candidates, {scene['n_nearby']} within the margin, "
        f"{scene['n_contacts']} touching (links {scene['contact_links']}); "
        f"{scene['n_contacts_straight']} touching with the arm straight, "
        f"{scene['n_contacts_five']} on the simulation benchmark's truss.",
        "",
        "| contact evaluation (N = 24) | median [µs] (min–max) | × hrsm geometry |",
        "| --- | --- | --- |",
    ]
    base = result["timings"]["contact_geometry_nearby_pairs"]["median_us"]
    for name, timing in result["timings"].items():
        rows.append(
            f"| {name} | {timing['median_us']:.1f} ({timing['min_us']:.1f}–"
            f"{timing['max_us']:.1f}) | {timing['median_us'] / base:.2f} |"
        )
    rows += [
        "",
        "| N links | pairs | touching | ContactModel.evaluate [µs] | numpy eq. (8) [µs] |",
        "| --- | --- | --- | --- | --- |",
    ]
    for n_links, entry in result["scaling"].items():
        numpy_entry = result["segment_distance_numpy"][n_links]
        rows.append(
            f"| {n_links} | {entry['n_pairs']} | {entry['n_contacts']} | "
            f"{entry['contact_model_evaluate']['median_us']:.1f} | "
            f"{numpy_entry['median_us']:.1f} |"
        )
    rows.append("")
    rows.append(
        "Cost ~ N^k: "
        + ", ".join(f"{k} k = {v:.2f}" for k, v in result["scaling_exponent"].items())
    )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    args = parser.parse_args(argv)
    results = run(quick=args.quick)
    print("\n".join(table(results)))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as stream:
            json.dump(results, stream, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
