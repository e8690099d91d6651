"""The contact laws and the contact kernels in numpy: the readable forms of hrsm.contact.kernel.

Two parts:

* the array laws, vectorised over contacts: :func:`hysteresis_damping` and
  :func:`flores_normal_force` (eqs. (9)-(10)), :func:`stribeck_friction_coefficient` and
  :func:`stribeck_friction_force` (§3.2, Table 3), :func:`point_jacobian_world` and
  :func:`generalized_contact_force` (eq. (4)'s F_e terms, one ``pin.getJointJacobian`` per
  body), :func:`detect_contacts` (the contacts of coal's distance queries);
* the kernels' references with their signatures, reading the same :class:`ContactParams` /
  :class:`ContactWork` attributes: :func:`placements`, :func:`joint_jacobian`,
  :func:`narrow_phase`, :func:`contact_forces` and :func:`contact_step`
  (``tests/test_kernels_contact.py`` holds each to its kernel at 1e-12).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from hrsm.contact import (
    FRICTION_REGULARISATION_VELOCITY,
    IMPACT_SPEED_FLOOR,
    Contact,
    ContactGeometry,
    GeneralizedContactForce,
    PairDistance,
    contact_normal,
)
from hrsm.contact.kernel import JOINT_RZ, JOINT_SPHERICAL, STAGE_HAND_BACK
from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.geometry import closest_points_segments, cross, skew
from hrsm.params import ContactMaterial
from hrsm.validation import finite, positive

_TINY = np.finfo(float).tiny


# --------------------------------------------------------------------------------------------
# the array laws
# --------------------------------------------------------------------------------------------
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
    """Hysteresis damping factor χ = 8 (1 − Cr) K / (5 Cr δ̇⁽⁻⁾) [N s/m^(n+1)]. Eq. (10)."""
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
    """f_n = K δⁿ (1 + 8 (1 − Cr) δ̇ / (5 Cr δ̇⁽⁻⁾)) ≥ 0 [N], vectorised. Eqs. (9)-(10).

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


def stribeck_friction_coefficient(speed: npt.ArrayLike, material: ContactMaterial) -> np.ndarray:
    """μ(v) = μd + (μs − μd) exp(−(|v|/v_s)^δs), the shape of ``speed`` [m/s]."""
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
    """f_t = −μ(|v_t|) f_n tanh(|v_t|/v_ε) v_t/|v_t| [N], (n, 3) (or (3,) for a (3,) v_t).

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
    # at v_t = 0 the guarded division gives tanh(0) / tiny = 0: the continuous limit
    direction_scale = np.tanh(speed / v_eps) / np.maximum(speed, _TINY)
    force = (-_stribeck_coefficient(speed, material) * f_n * direction_scale)[:, np.newaxis]
    force = force * velocity
    return force[0] if single else force


def point_jacobian_world(
    model: pin.Model, data: pin.Data, joint_id: int, point_world: npt.ArrayLike
) -> np.ndarray:
    """J_p = J_lin − [p]× J_ang (3, nv) of the point of joint ``joint_id``'s body at p.

    From ``pin.getJointJacobian(..., WORLD)`` (``computeJointJacobians`` called); zeros for
    the universe.
    """
    if joint_id == 0:
        return np.zeros((3, model.nv))
    J = pin.getJointJacobian(model, data, joint_id, pin.ReferenceFrame.WORLD)
    return J[:3] - skew(point_world) @ J[3:]


def generalized_contact_force(
    model: pin.Model,
    data: pin.Data,
    contacts: Sequence[Contact],
    forces_world: npt.ArrayLike,
    object_joint_id: int | None = None,
) -> GeneralizedContactForce:
    """τ_c = Σ (J_link − J_other)ᵀ F, a loop with one Jacobian per body; the object's wrench.

    Runs ``pin.computeJointJacobians(model, data)`` (forward kinematics fresh in ``data``).

    Raises:
        InvalidParameterError: ``forces_world`` has the wrong shape or is not finite.
    """
    forces = np.asarray(forces_world, dtype=float).reshape(-1, 3)
    if forces.shape[0] != len(contacts) or not np.isfinite(forces).all():
        raise InvalidParameterError(
            "forces_world", forces.shape, f"finite, shape ({len(contacts)}, 3)"
        )
    tau = np.zeros(model.nv)
    object_force = np.zeros(3)
    object_moment = np.zeros(3)
    if not contacts:
        return GeneralizedContactForce(tau, object_force, object_moment)
    pin.computeJointJacobians(model, data)
    centre = data.oMi[object_joint_id].translation.copy() if object_joint_id is not None else None
    world = pin.ReferenceFrame.WORLD
    for contact, force in zip(contacts, forces, strict=True):
        pair = contact.pair
        point = contact.point_world
        # J_pᵀ F = J_worldᵀ [F; p × F]: the force as a wrench about the world origin
        wrench = np.concatenate((force, cross(point, force)))
        tau += pin.getJointJacobian(model, data, pair.link_joint_id, world).T @ wrench
        if pair.other_joint_id != 0:
            tau -= pin.getJointJacobian(model, data, pair.other_joint_id, world).T @ wrench
        if centre is not None and pair.other_joint_id == object_joint_id:
            object_force -= force
            object_moment -= cross(point - centre, force)
    return GeneralizedContactForce(tau, object_force, object_moment)


def detect_contacts(
    geometry: ContactGeometry,
    nearby: tuple[PairDistance, ...],
    previous_normals: Mapping[int, npt.ArrayLike] | None = None,
    sticking_velocity: float = FRICTION_REGULARISATION_VELOCITY,
) -> tuple[Contact, ...]:
    """The contacts (signed distance < 0) among ``nearby``, with their relative velocities.

    coal's normal, normalised, unless it may be degenerate (not unit, or deeper than the
    link's radius): :func:`hrsm.contact.contact_normal` decides then. The relative spatial
    velocity of a pair is J (m ∘ v) (``geometry.jacobian_world``, ``relative_support``).

    Raises:
        InvalidStateError: A pair touches and the last update had no velocity.
    """
    previous_normals = {} if previous_normals is None else previous_normals
    contacts = []
    for found in nearby:
        if not found.distance < 0.0:
            continue
        v = geometry.velocity
        if v is None:
            raise InvalidStateError(
                "v", None, "velocities: call ContactGeometry.update(q, v) before velocity queries"
            )
        pair = found.pair
        depth = -float(found.distance)
        normal = np.asarray(found.normal_world, dtype=float)
        norm = math.sqrt(float(normal @ normal))
        if abs(norm - 1.0) > 1e-6 or depth > pair.link_radius:
            normal = contact_normal(geometry, found, previous_normals.get(pair.index))
        else:
            normal = normal / norm
        link, other = np.asarray(found.point_link_world), np.asarray(found.point_other_world)
        point = 0.5 * (link + other)
        twist = geometry.jacobian_world @ (geometry.relative_support[pair.index] * v)
        velocity = twist[:3] + cross(twist[3:], point)
        normal_velocity = float(velocity @ normal)
        slip = velocity - normal_velocity * normal
        contacts.append(
            Contact(
                pair=pair,
                point_link_world=link,
                point_other_world=other,
                point_world=point,
                normal_world=normal,
                depth=depth,
                depth_rate=-normal_velocity,
                tangential_velocity_world=slip,
                sticking=bool(slip @ slip < sticking_velocity**2),
            )
        )
    return tuple(contacts)


# --------------------------------------------------------------------------------------------
# the kernels' references (same signatures as hrsm.contact.kernel)
# --------------------------------------------------------------------------------------------
def _joint_rotation(kind: int, q: np.ndarray, iq: int) -> tuple[np.ndarray, np.ndarray]:
    """(R_joint, offset) of a joint of ``kind`` at q: its motion as Pinocchio models it."""
    if kind <= JOINT_RZ:
        axis = np.zeros(3)
        axis[kind] = 1.0
        return pin.AngleAxis(q[iq], axis).matrix(), np.zeros(3)
    first = iq if kind == JOINT_SPHERICAL else iq + 3
    x, y, z, w = q[first : first + 4]
    offset = np.zeros(3) if kind == JOINT_SPHERICAL else q[iq : iq + 3]
    return pin.Quaternion(w, x, y, z).matrix(), offset


def placements(params, work, q: np.ndarray) -> None:
    """Every joint's world placement oMi = oMi[parent] · jointPlacement · M_joint(q)."""
    work.rotation[0] = np.eye(3)
    work.translation[0] = 0.0
    for i in range(1, len(params.parents)):
        R_joint, offset = _joint_rotation(int(params.kinds[i]), q, int(params.idx_q[i]))
        R_local = params.joint_rotation[i] @ R_joint
        t_local = params.joint_translation[i] + params.joint_rotation[i] @ offset
        p = params.parents[i]
        work.rotation[i] = work.rotation[p] @ R_local
        work.translation[i] = work.translation[p] + work.rotation[p] @ t_local


def joint_jacobian(params, work) -> None:
    """``data.J`` from the placements: [p × a; a] per rotation axis, [R; 0] per translation."""
    for i in range(1, len(params.kinds)):
        kind, iv = int(params.kinds[i]), int(params.idx_v[i])
        R, p = work.rotation[i], work.translation[i]
        if kind <= JOINT_RZ:
            axes, column = R[:, kind : kind + 1], iv
        elif kind == JOINT_SPHERICAL:
            axes, column = R, iv
        else:
            work.jacobian[:3, iv : iv + 3] = R
            work.jacobian[3:, iv : iv + 3] = 0.0
            axes, column = R, iv + 3
        for k in range(axes.shape[1]):
            work.jacobian[:3, column + k] = cross(p, axes[:, k])
            work.jacobian[3:, column + k] = axes[:, k]


def _surface(a1, a2, radius_a, b1, b2, radius_b, cylinder: bool):
    """(distance, witness on A, witness on B, normal from B into A, valid) of one pair."""
    closest = closest_points_segments(a1, a2, b1, b2)
    length = float(closest.distance[0])
    offset = closest.point_a[0] - closest.point_b[0]
    normal = offset / length if length > 0.0 else np.full(3, np.nan)
    valid = length > 0.0
    if cylinder:  # the whole capsule between the planes of the end faces, t interior
        axis = b2 - b1
        half = 0.5 * float(np.linalg.norm(axis))
        centre = 0.5 * (b1 + b2)
        inside = (
            half > 0.0
            and max(abs((a1 - centre) @ axis), abs((a2 - centre) @ axis)) / (2.0 * half) + radius_a
            < half
        )
        valid = valid and inside and 0.0 < float(closest.t[0]) < 1.0
    return (
        length - radius_a - radius_b,
        closest.point_a[0] - radius_a * normal,
        closest.point_b[0] + radius_b * normal,
        normal,
        valid,
    )


def narrow_phase(params, work) -> tuple[int, int]:
    """The pairs within the margin by eq. (8) (bounding spheres first), coal's listed."""
    R = work.rotation[params.geometry_joint]
    centres = work.translation[params.geometry_joint] + np.einsum(
        "gij,gj->gi", R, params.centre_local
    )
    half_axes = np.einsum("gij,gj->gi", R, params.axis_local) * params.half_lengths[:, None]
    starts, ends = centres - half_axes, centres + half_axes
    k = h = 0
    for pair, (ga, gb) in enumerate(params.pair_geometries):
        ra, rb = params.pair_radii[pair]
        reach = params.half_lengths[ga] + ra + params.half_lengths[gb] + rb + params.margin
        gap = centres[ga] - centres[gb]
        if gap @ gap > reach * reach:
            continue
        ends_of_pair = (starts[ga], ends[ga], ra, starts[gb], ends[gb], rb)
        found = _surface(*ends_of_pair, False)
        if params.pair_cylinder[pair]:
            if not found[0] < params.margin:
                continue
            found = _surface(*ends_of_pair, True)
            found = (*found[:4], found[4] and not params.pair_coal[pair])
        if not found[4]:
            work.hand_back[h] = pair
            h += 1
            continue
        if not found[0] < params.margin:
            continue
        work.indices[k] = pair
        work.distances[k] = found[0]
        work.points_link[k], work.points_other[k], work.normals[k] = found[1:4]
        k += 1
    return k, h


def contact_forces(params, work, k: int, jacobian: np.ndarray, v: np.ndarray) -> int:
    """Contacts, Flores and Stribeck forces, τ_c and the object's wrench of the k near rows."""
    rows = range(k)
    work.needs_normal[:k] = False
    for r in rows:
        if work.distances[r] < 0.0 and not work.fixed[r]:
            norm = float(np.linalg.norm(work.normals[r]))
            deep = -work.distances[r] > params.link_radius[work.indices[r]]
            work.needs_normal[r] = abs(norm - 1.0) > 1e-6 or deep
    flagged = int(work.needs_normal[:k].sum())
    if flagged:
        return -flagged
    work.tau[:] = 0.0
    work.wrench[:] = 0.0
    v_eps = params.regularisation_velocity
    floor = params.impact_speed_floor
    n = 0
    for r in rows:
        if not work.distances[r] < 0.0:
            continue
        pair = work.indices[r]
        depth = -work.distances[r]
        normal = work.normals[r]
        if not work.fixed[r]:
            normal = normal / np.linalg.norm(normal)
        point = 0.5 * (work.points_link[r] + work.points_other[r])
        m = params.relative_support[pair]
        twist = jacobian @ (m * v)
        velocity = twist[:3] + cross(twist[3:], point)
        normal_velocity = velocity @ normal
        slip = velocity - normal_velocity * normal
        slip_speed = float(np.linalg.norm(slip))
        rate = -normal_velocity
        K_curved, K_flat, restitution, exponent, mu_d, mu_s, v_s, delta_s = params.laws[pair]
        threshold = params.face_threshold[pair]
        axial = work.face_axis[pair] @ (work.points_other[r] - work.face_centre[pair])
        K = K_flat if threshold < math.inf and abs(axial) >= threshold else K_curved
        speed = work.stored_speed[pair]
        if speed < 0.0:
            speed = max(rate, floor)
        chi_over_K = 8.0 * (1.0 - restitution) / (5.0 * restitution * max(speed, floor))
        f_n = max(K * max(depth, 0.0) ** exponent * (1.0 + chi_over_K * rate), 0.0)
        mu = mu_d + (mu_s - mu_d) * math.exp(-((slip_speed / v_s) ** delta_s))
        f_t = -mu * f_n * math.tanh(slip_speed / v_eps) / max(slip_speed, _TINY) * slip
        force = f_n * normal + f_t
        work.tau[:] += m * (jacobian.T @ np.concatenate((force, cross(point, force))))
        if params.on_object[pair]:
            work.wrench[:3] -= force
            work.wrench[3:] -= cross(point - work.object_centre, force)
        work.rows[n] = (
            depth,
            rate,
            *point,
            *normal,
            *slip,
            slip_speed,
            1.0 if slip @ slip < v_eps * v_eps else 0.0,
            K,
            speed,
            f_n,
            *force,
            *f_t,
        )
        work.contact_rows[n] = r
        n += 1
    return n


def contact_step(params, work, q: np.ndarray, v: np.ndarray) -> int:
    """The forces of an RK4 stage at (q, v); :data:`STAGE_HAND_BACK` where evaluate must run.

    :func:`placements`, :func:`narrow_phase`, :func:`joint_jacobian`, the object's frame and
    :func:`contact_forces` in sequence.
    """
    if not (np.isfinite(q).all() and np.isfinite(v).all()):
        return STAGE_HAND_BACK
    for i in params.quaternions:
        if abs(float(q[i : i + 4] @ q[i : i + 4]) - 1.0) > 1e-6:
            return STAGE_HAND_BACK
    placements(params, work, q)
    k, h = narrow_phase(params, work)
    work.near_count[0] = k
    if h > 0:
        return STAGE_HAND_BACK
    work.tau[:] = 0.0
    work.wrench[:] = 0.0
    if k == 0:
        return 0
    joint_jacobian(params, work)
    g = params.object_geometry
    if g >= 0:
        j = params.geometry_joint[g]
        R, t = work.rotation[j], work.translation[j]
        work.face_axis[params.object_pairs] = R @ params.axis_local[g]
        work.face_centre[params.object_pairs] = t + R @ params.centre_local[g]
        work.object_centre[:] = t
    work.fixed[:k] = False
    n = contact_forces(params, work, k, work.jacobian, v)
    if n < 0 or not np.isfinite(work.tau).all():
        return STAGE_HAND_BACK
    return n
