"""The contact hot path, compiled with numba: one call per contact evaluation.

:func:`contact_kernel` takes what the C++ side produced for one state (the pairs within the
contact margin with coal's signed distances, witness points and normals; the world-frame
Jacobian ``data.J`` of every dof after one ``pin.computeJointJacobians``; the velocity) and the
per-pair tables of :class:`hrsm.contact.ContactModel` (relative supports, Hertz stiffnesses
and materials, cylinder end-face frames, the impact-speed memory), and returns in one call
every contact's kinematics, the Flores normal force (eqs. (9)-(10)), the regularised
Coulomb-Stribeck friction, τ_c = Σ_c m_c ∘ (Jᵀ [F_c; p_c × F_c]) and the free object's wrench.
The laws are the same operations as the array references
(:func:`hrsm.contact.flores_normal_force`, :func:`hrsm.contact.stribeck_friction_force`,
:func:`hrsm.contact.generalized_contact_force`), on scalars in explicit loops.

Pairs whose normal may be degenerate (not unit, or penetrating deeper than the link's radius:
the axes may intersect) are handed back: the kernel flags them and returns a negative count;
the caller repairs their normals with :func:`hrsm.contact.contact_normal` and calls again.

:func:`closest_points_segments_scalar` and :func:`capsule_distance_kernel` are the closed form
of eq. (8) (segment-segment, capsule-capsule and capsule-cylinder side) in the same style,
held equal to :mod:`hrsm.contact.segment_distance` by a test.

The compiled code is cached on disk (``@njit(cache=True)``), in the folder
:func:`hrsm.jit.numba_cache_dir` chooses (re-exported here).
"""

from __future__ import annotations

import math

import numpy as np

from hrsm.jit import njit, numba_cache_dir

__all__ = [
    "JOINT_FREE_FLYER",
    "JOINT_RX",
    "JOINT_RY",
    "JOINT_RZ",
    "JOINT_SPHERICAL",
    "LAW_COLUMNS",
    "ROW_COLUMNS",
    "STAGE_HAND_BACK",
    "capsule_distance_kernel",
    "closest_points_segments_scalar",
    "contact_kernel",
    "jacobian_kernel",
    "narrow_phase_kernel",
    "numba_cache_dir",
    "placements_kernel",
    "stage_contact_kernel",
    "stage_work_arrays",
]


#: Columns of the per-pair law table: Hertz stiffness of a lateral and of an end-face contact
#: [N/m^n], restitution Cr, exponent n, μd, μs, Stribeck velocity v_s [m/s], exponent δs.
LAW_COLUMNS = ("K_curved", "K_flat", "Cr", "n", "mu_d", "mu_s", "v_s", "delta_s")
#: Columns of a contact row written by :func:`contact_kernel` (world frame, SI units).
ROW_COLUMNS = (
    "depth",
    "depth_rate",
    "px",
    "py",
    "pz",
    "nx",
    "ny",
    "nz",
    "tx",
    "ty",
    "tz",
    "slip_speed",
    "sticking",
    "K",
    "impact_speed",
    "f_n",
    "fx",
    "fy",
    "fz",
    "ftx",
    "fty",
    "ftz",
)
_TINY = float(np.finfo(float).tiny)
_PARALLEL_TOLERANCE = 1e-12  # as hrsm.contact.segment_distance.PARALLEL_TOLERANCE


@njit(cache=True)
def contact_kernel(
    indices: np.ndarray,
    distances: np.ndarray,
    points_link: np.ndarray,
    points_other: np.ndarray,
    normals: np.ndarray,
    fixed: np.ndarray,
    jacobian: np.ndarray,
    v: np.ndarray,
    relative_support: np.ndarray,
    link_radius: np.ndarray,
    laws: np.ndarray,
    on_object: np.ndarray,
    face_axis: np.ndarray,
    face_centre: np.ndarray,
    face_threshold: np.ndarray,
    stored_speed: np.ndarray,
    impact_speed_floor: float,
    regularisation_velocity: float,
    object_centre: np.ndarray,
    rows: np.ndarray,
    contact_rows: np.ndarray,
    needs_normal: np.ndarray,
    tau: np.ndarray,
    wrench: np.ndarray,
) -> int:
    """Contacts, forces and τ_c of the pairs within the margin, in one pass. Eqs. (9)-(10).

    Args:
        indices: Pair index of each near row, (k,) int.
        distances: coal's signed distance of each row in [m], (k,); < 0 is touching.
        points_link: Witness point on the link in [m], world frame, (k, 3).
        points_other: Witness point on the other body in [m], (k, 3).
        normals: Normal from the other body into the link, (k, 3): coal's (normalised here)
            or, where ``fixed``, a repaired unit normal used as is.
        fixed: Rows whose normal was repaired by the caller, (k,) bool.
        jacobian: World-frame Jacobian of every dof, ``data.J``, (6, nv).
        v: World velocity, (nv,).
        relative_support: m = s_link − s_other of every pair, (n_pairs, nv).
        link_radius: The link capsule's radius of every pair in [m], (n_pairs,).
        laws: Per-pair law table, (n_pairs, 8), columns :data:`LAW_COLUMNS`.
        on_object: Whether the other body of each pair is the free object, (n_pairs,) bool.
        face_axis: Unit axis of the other cylinder of each pair, world frame, (n_pairs, 3).
        face_centre: Its centre in [m], (n_pairs, 3).
        face_threshold: |axial coordinate| of a witness point from which it is on an end
            face, in [m], (n_pairs,); inf for a capsule.
        stored_speed: Remembered impact speed δ̇⁽⁻⁾ of each pair in [m/s], (n_pairs,); < 0
            where the pair has none (first touch: this state's δ̇, floored).
        impact_speed_floor: Floor on δ̇⁽⁻⁾ in [m/s].
        regularisation_velocity: v_ε of the friction law in [m/s] (also the sticking
            threshold).
        object_centre: The free object's centre in [m], (3,) (unused without one).
        rows: Output, one row per contact, (k, 22), columns :data:`ROW_COLUMNS`.
        contact_rows: Output, the near row of each contact, (k,) int.
        needs_normal: Output, rows whose normal the caller must repair, (k,) bool.
        tau: Output, τ_c in joint space, (nv,).
        wrench: Output, the object's contact force [N] and moment about its centre [N m],
            world frame, (6,).

    Returns:
        The number of contacts n ≥ 0 (rows[:n]), or −(number of rows to repair) < 0.
    """
    k = indices.shape[0]
    nv = v.shape[0]
    flagged = 0
    for r in range(k):
        needs_normal[r] = False
        if distances[r] < 0.0 and not fixed[r]:
            nx, ny, nz = normals[r, 0], normals[r, 1], normals[r, 2]
            norm = math.sqrt(nx * nx + ny * ny + nz * nz)
            if abs(norm - 1.0) > 1e-6 or -distances[r] > link_radius[indices[r]]:
                needs_normal[r] = True
                flagged += 1
    if flagged > 0:
        return -flagged
    for j in range(nv):
        tau[j] = 0.0
    for j in range(6):
        wrench[j] = 0.0
    cx, cy, cz = object_centre[0], object_centre[1], object_centre[2]
    threshold = regularisation_velocity * regularisation_velocity
    n = 0
    for r in range(k):
        if not distances[r] < 0.0:
            continue
        pair = indices[r]
        depth = -distances[r]
        nx, ny, nz = normals[r, 0], normals[r, 1], normals[r, 2]
        if not fixed[r]:
            norm = math.sqrt(nx * nx + ny * ny + nz * nz)
            nx, ny, nz = nx / norm, ny / norm, nz / norm
        ax, ay, az = points_link[r, 0], points_link[r, 1], points_link[r, 2]
        bx, by, bz = points_other[r, 0], points_other[r, 1], points_other[r, 2]
        px, py, pz = 0.5 * (ax + bx), 0.5 * (ay + by), 0.5 * (az + bz)
        # relative spatial velocity J (m ∘ v), linear part at the world origin, then at p
        lx = ly = lz = wx = wy = wz = 0.0
        for j in range(nv):
            mv = relative_support[pair, j] * v[j]
            if mv != 0.0:
                lx += jacobian[0, j] * mv
                ly += jacobian[1, j] * mv
                lz += jacobian[2, j] * mv
                wx += jacobian[3, j] * mv
                wy += jacobian[4, j] * mv
                wz += jacobian[5, j] * mv
        rx = lx + (wy * pz - wz * py)
        ry = ly + (wz * px - wx * pz)
        rz = lz + (wx * py - wy * px)
        normal_velocity = rx * nx + ry * ny + rz * nz
        tx = rx - normal_velocity * nx
        ty = ry - normal_velocity * ny
        tz = rz - normal_velocity * nz
        slip_squared = tx * tx + ty * ty + tz * tz
        slip = math.sqrt(slip_squared)
        rate = -normal_velocity
        # Hertz stiffness of a lateral or end-face contact
        on_face = False
        if face_threshold[pair] < math.inf:
            axial = (
                face_axis[pair, 0] * (bx - face_centre[pair, 0])
                + face_axis[pair, 1] * (by - face_centre[pair, 1])
                + face_axis[pair, 2] * (bz - face_centre[pair, 2])
            )
            on_face = abs(axial) >= face_threshold[pair]
        K = laws[pair, 1] if on_face else laws[pair, 0]
        # δ̇⁽⁻⁾ remembered from the first touch, else this state's δ̇ (eq. (10))
        speed = stored_speed[pair]
        if speed < 0.0:
            speed = max(rate, impact_speed_floor)
        restitution, exponent = laws[pair, 2], laws[pair, 3]
        chi_over_K = (
            8.0 * (1.0 - restitution) / (5.0 * restitution * max(speed, impact_speed_floor))
        )
        f_n = max(K * max(depth, 0.0) ** exponent * (1.0 + chi_over_K * rate), 0.0)
        # regularised Coulomb-Stribeck friction f_t = s v_t
        mu_d, mu_s = laws[pair, 4], laws[pair, 5]
        mu = mu_d + (mu_s - mu_d) * math.exp(-((slip / laws[pair, 6]) ** laws[pair, 7]))
        scale = -mu * f_n * (math.tanh(slip / regularisation_velocity) / max(slip, _TINY))
        ftx, fty, ftz = scale * tx, scale * ty, scale * tz
        fx, fy, fz = f_n * nx + ftx, f_n * ny + fty, f_n * nz + ftz
        # τ_c += m ∘ (Jᵀ [F; p × F])
        mx, my, mz = py * fz - pz * fy, pz * fx - px * fz, px * fy - py * fx
        for j in range(nv):
            m = relative_support[pair, j]
            if m != 0.0:
                tau[j] += m * (
                    jacobian[0, j] * fx
                    + jacobian[1, j] * fy
                    + jacobian[2, j] * fz
                    + jacobian[3, j] * mx
                    + jacobian[4, j] * my
                    + jacobian[5, j] * mz
                )
        if on_object[pair]:  # −F on the object at p, moment about its centre
            qx, qy, qz = px - cx, py - cy, pz - cz
            wrench[0] -= fx
            wrench[1] -= fy
            wrench[2] -= fz
            wrench[3] -= qy * fz - qz * fy
            wrench[4] -= qz * fx - qx * fz
            wrench[5] -= qx * fy - qy * fx
        row = rows[n]
        row[0], row[1] = depth, rate
        row[2], row[3], row[4] = px, py, pz
        row[5], row[6], row[7] = nx, ny, nz
        row[8], row[9], row[10] = tx, ty, tz
        row[11] = slip
        row[12] = 1.0 if slip_squared < threshold else 0.0
        row[13], row[14], row[15] = K, speed, f_n
        row[16], row[17], row[18] = fx, fy, fz
        row[19], row[20], row[21] = ftx, fty, ftz
        contact_rows[n] = r
        n += 1
    return n


@njit(cache=True)
def closest_points_segments_scalar(
    a1: np.ndarray, a2: np.ndarray, b1: np.ndarray, b2: np.ndarray, out: np.ndarray
) -> None:
    """Closest points of segments A1A2 and B1B2 (eq. (8)), one pair, into ``out``.

    The scalar form of :func:`hrsm.contact.closest_points_segments` (Ericson's clamped
    closed form, same degenerate and parallel rules).

    Args:
        a1: Start of segment A in [m], (3,).
        a2: End of segment A in [m], (3,).
        b1: Start of segment B in [m], (3,).
        b2: End of segment B in [m], (3,).
        out: Output (9,): l_AB, P_A (3), P_B (3), s, t.
    """
    d1x, d1y, d1z = a2[0] - a1[0], a2[1] - a1[1], a2[2] - a1[2]
    d2x, d2y, d2z = b2[0] - b1[0], b2[1] - b1[1], b2[2] - b1[2]
    rx, ry, rz = a1[0] - b1[0], a1[1] - b1[1], a1[2] - b1[2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    b = d1x * d2x + d1y * d2y + d1z * d2z
    c = d1x * rx + d1y * ry + d1z * rz
    f = d2x * rx + d2y * ry + d2z * rz
    a_point = a <= _TINY
    e_point = e <= _TINY
    a_safe = 1.0 if a_point else a
    e_safe = 1.0 if e_point else e
    denom = a * e - b * b
    parallel = denom <= _PARALLEL_TOLERANCE * a * e
    s = 0.0 if parallel else min(max((b * f - c * e) / denom, 0.0), 1.0)
    t = (b * s + f) / e_safe
    if t < 0.0:
        s = min(max(-c / a_safe, 0.0), 1.0)
    elif t > 1.0:
        s = min(max((b - c) / a_safe, 0.0), 1.0)
    t = min(max(t, 0.0), 1.0)
    if a_point:
        s = 0.0
    if a_point and e_point:
        t = 0.0
    elif a_point:
        t = min(max(f / e_safe, 0.0), 1.0)
    elif e_point:
        s = min(max(-c / a_safe, 0.0), 1.0)
        t = 0.0
    pax, pay, paz = a1[0] + s * d1x, a1[1] + s * d1y, a1[2] + s * d1z
    pbx, pby, pbz = b1[0] + t * d2x, b1[1] + t * d2y, b1[2] + t * d2z
    dx, dy, dz = pax - pbx, pay - pby, paz - pbz
    out[0] = math.sqrt(dx * dx + dy * dy + dz * dz)
    out[1], out[2], out[3] = pax, pay, paz
    out[4], out[5], out[6] = pbx, pby, pbz
    out[7], out[8] = s, t


@njit(cache=True)
def capsule_distance_kernel(
    a1: np.ndarray,
    a2: np.ndarray,
    radius_a: float,
    b1: np.ndarray,
    b2: np.ndarray,
    radius_b: float,
    cylinder: bool,
    out: np.ndarray,
) -> bool:
    """Signed distance of capsule A to capsule B or to the side of cylinder B. Eq. (8).

    The scalar form of :func:`hrsm.contact.capsule_capsule_distance` and
    :func:`hrsm.contact.capsule_cylinder_side_distance`.

    Args:
        a1: Axis start of capsule A in [m], (3,).
        a2: Axis end of capsule A in [m], (3,).
        radius_a: r_A in [m].
        b1: Axis start of capsule (or cylinder) B in [m], (3,).
        b2: Axis end of B in [m], (3,).
        radius_b: r_B in [m].
        cylinder: B is a cylinder (only its lateral surface is handled).
        out: Output (10,): distance l_AB − r_A − r_B, witness on A (3), witness on B (3),
            normal from B into A (3).

    Returns:
        Whether the closed form applies: false where the axes intersect (undefined normal)
        or, for a cylinder, unless the whole capsule lies between the planes of its end
        faces (an end face or rim may be nearest: hand the pair to coal). Where true for a
        cylinder, :func:`hrsm.contact.capsule_cylinder_side_distance` is valid too and equal.
    """
    closest = np.empty(9)
    closest_points_segments_scalar(a1, a2, b1, b2, closest)
    length = closest[0]
    valid = length > 0.0
    if cylinder:
        # the closed form is the distance to the infinite cylinder: exact when the whole
        # capsule lies between the planes of the end faces (then no face can be nearer)
        ux, uy, uz = b2[0] - b1[0], b2[1] - b1[1], b2[2] - b1[2]
        half = 0.5 * math.sqrt(ux * ux + uy * uy + uz * uz)
        cx, cy, cz = 0.5 * (b1[0] + b2[0]), 0.5 * (b1[1] + b2[1]), 0.5 * (b1[2] + b2[2])
        inside = half > 0.0
        if inside:
            u1 = ((a1[0] - cx) * ux + (a1[1] - cy) * uy + (a1[2] - cz) * uz) / (2.0 * half)
            u2 = ((a2[0] - cx) * ux + (a2[1] - cy) * uy + (a2[2] - cz) * uz) / (2.0 * half)
            inside = max(abs(u1), abs(u2)) + radius_a < half
        valid = valid and inside and 0.0 < closest[8] < 1.0
    if length > 0.0:
        nx = (closest[1] - closest[4]) / length
        ny = (closest[2] - closest[5]) / length
        nz = (closest[3] - closest[6]) / length
    else:
        nx = ny = nz = math.nan
    out[0] = length - radius_a - radius_b
    out[1], out[2], out[3] = (
        closest[1] - radius_a * nx,
        closest[2] - radius_a * ny,
        closest[3] - radius_a * nz,
    )
    out[4], out[5], out[6] = (
        closest[4] + radius_b * nx,
        closest[5] + radius_b * ny,
        closest[6] + radius_b * nz,
    )
    out[7], out[8], out[9] = nx, ny, nz
    return valid


#: Joint kinds of :func:`placements_kernel` (the joints hrsm builds).
JOINT_RX, JOINT_RY, JOINT_RZ, JOINT_SPHERICAL, JOINT_FREE_FLYER = 0, 1, 2, 3, 4


@njit(cache=True)
def _quaternion_matrix(x: float, y: float, z: float, w: float, out: np.ndarray) -> None:
    """Rotation matrix of the unit quaternion [x, y, z, w] (Pinocchio's order) into ``out``."""
    out[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    out[0, 1] = 2.0 * (x * y - z * w)
    out[0, 2] = 2.0 * (x * z + y * w)
    out[1, 0] = 2.0 * (x * y + z * w)
    out[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    out[1, 2] = 2.0 * (y * z - x * w)
    out[2, 0] = 2.0 * (x * z - y * w)
    out[2, 1] = 2.0 * (y * z + x * w)
    out[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True)
def placements_kernel(
    q: np.ndarray,
    parents: np.ndarray,
    kinds: np.ndarray,
    idx_q: np.ndarray,
    joint_rotation: np.ndarray,
    joint_translation: np.ndarray,
    rotation: np.ndarray,
    translation: np.ndarray,
) -> None:
    """Forward kinematics: every joint's placement in the world, oMi = oMi[parent] liMi.

    liMi = jointPlacement · M_joint(q), as Pinocchio computes it, for revolute joints about
    x, y, z, spherical and free-flyer joints (quaternions [x, y, z, w], unit).

    Args:
        q: Configuration, (nq,).
        parents: Parent joint of each joint, (njoints,) int (joint 0 is the universe).
        kinds: ``JOINT_*`` kind of each joint, (njoints,) int.
        idx_q: First configuration index of each joint, (njoints,) int.
        joint_rotation: Rotation of ``model.jointPlacements``, (njoints, 3, 3).
        joint_translation: Translation of ``model.jointPlacements`` in [m], (njoints, 3).
        rotation: Output, world rotation of each joint, (njoints, 3, 3).
        translation: Output, world position of each joint in [m], (njoints, 3).
    """
    local = np.empty((3, 3))
    offset = np.empty(3)
    local_rotation = np.empty((3, 3))
    local_translation = np.empty(3)
    rotation[0] = np.eye(3)
    translation[0] = 0.0
    for i in range(1, parents.shape[0]):
        kind = kinds[i]
        iq = idx_q[i]
        offset[:] = 0.0
        if kind <= JOINT_RZ:
            c, s = math.cos(q[iq]), math.sin(q[iq])
            local[:] = 0.0
            a, b = (kind + 1) % 3, (kind + 2) % 3
            local[kind, kind] = 1.0
            local[a, a] = c
            local[a, b] = -s
            local[b, a] = s
            local[b, b] = c
        elif kind == JOINT_SPHERICAL:
            _quaternion_matrix(q[iq], q[iq + 1], q[iq + 2], q[iq + 3], local)
        else:
            _quaternion_matrix(q[iq + 3], q[iq + 4], q[iq + 5], q[iq + 6], local)
            offset[0], offset[1], offset[2] = q[iq], q[iq + 1], q[iq + 2]
        # liMi = jointPlacement M_joint: R = Rp Rj, t = Rp tj + tp
        for r in range(3):
            acc = joint_translation[i, r]
            for m in range(3):
                acc += joint_rotation[i, r, m] * offset[m]
            local_translation[r] = acc
            for col in range(3):
                acc = 0.0
                for m in range(3):
                    acc += joint_rotation[i, r, m] * local[m, col]
                local_rotation[r, col] = acc
        # oMi = oMi[parent] liMi
        p = parents[i]
        for r in range(3):
            acc = translation[p, r]
            for m in range(3):
                acc += rotation[p, r, m] * local_translation[m]
            translation[i, r] = acc
            for col in range(3):
                acc = 0.0
                for m in range(3):
                    acc += rotation[p, r, m] * local_rotation[m, col]
                rotation[i, r, col] = acc


@njit(cache=True)
def narrow_phase_kernel(
    rotation: np.ndarray,
    translation: np.ndarray,
    geometry_joint: np.ndarray,
    geometry_axis_local: np.ndarray,
    geometry_centre_local: np.ndarray,
    half_lengths: np.ndarray,
    pair_geometries: np.ndarray,
    pair_radii: np.ndarray,
    pair_cylinder: np.ndarray,
    pair_coal: np.ndarray,
    margin: float,
    indices: np.ndarray,
    distances: np.ndarray,
    points_link: np.ndarray,
    points_other: np.ndarray,
    normals: np.ndarray,
    hand_back: np.ndarray,
) -> tuple[int, int]:
    """The pairs within ``margin`` by the closed form of eq. (8), every pair, in pair order.

    Each geometry's axis segment is placed from its joint's placement; pairs whose bounding
    spheres are farther apart than the margin are skipped, and so are cylinder pairs whose
    enclosing capsule is; the others get :func:`capsule_distance_kernel`. Pairs the closed
    form does not cover (a cylinder's end face or rim, intersecting axes) are listed in
    ``hand_back`` for coal.

    Args:
        rotation: World rotation of each joint, (njoints, 3, 3) (:func:`placements_kernel`).
        translation: World position of each joint in [m], (njoints, 3).
        geometry_joint: Parent joint of each geometry object, (ngeoms,) int.
        geometry_axis_local: Its axis (local z of its placement) in its joint's frame,
            (ngeoms, 3).
        geometry_centre_local: Its centre in its joint's frame in [m], (ngeoms, 3).
        half_lengths: Half its axis length in [m], (ngeoms,).
        pair_geometries: Link and other geometry of each pair, (n_pairs, 2) int.
        pair_radii: Link and other radius of each pair in [m], (n_pairs, 2).
        pair_cylinder: Whether the other body of each pair is a cylinder, (n_pairs,) bool.
        pair_coal: Pairs always handed to coal when their bounding spheres are within the
            margin, (n_pairs,) bool.
        margin: Contact margin in [m].
        indices: Output, the near pairs, (n_pairs,) int (first k used).
        distances: Output, their signed distances in [m], (n_pairs,).
        points_link: Output, witness points on the links in [m], (n_pairs, 3).
        points_other: Output, witness points on the other bodies in [m], (n_pairs, 3).
        normals: Output, unit normals from the other body into the link, (n_pairs, 3).
        hand_back: Output, the pairs coal must compute, (n_pairs,) int (first h used).

    Returns:
        (k, h): the number of near pairs and of pairs handed back.
    """
    n_geometries = geometry_joint.shape[0]
    ends = np.empty((n_geometries, 2, 3))
    centres = np.empty((n_geometries, 3))
    for g in range(n_geometries):
        j = geometry_joint[g]
        for r in range(3):
            c = translation[j, r]
            a = 0.0
            for k in range(3):
                c += rotation[j, r, k] * geometry_centre_local[g, k]
                a += rotation[j, r, k] * geometry_axis_local[g, k]
            centres[g, r] = c
            ends[g, 0, r] = c - a * half_lengths[g]
            ends[g, 1, r] = c + a * half_lengths[g]
    out = np.empty(10)
    k = 0
    h = 0
    for pair in range(pair_geometries.shape[0]):
        ga, gb = pair_geometries[pair, 0], pair_geometries[pair, 1]
        ra, rb = pair_radii[pair, 0], pair_radii[pair, 1]
        dx = centres[ga, 0] - centres[gb, 0]
        dy = centres[ga, 1] - centres[gb, 1]
        dz = centres[ga, 2] - centres[gb, 2]
        reach = half_lengths[ga] + ra + half_lengths[gb] + rb + margin
        if dx * dx + dy * dy + dz * dz > reach * reach:
            continue
        a1, a2, b1, b2 = ends[ga, 0], ends[ga, 1], ends[gb, 0], ends[gb, 1]
        valid = capsule_distance_kernel(a1, a2, ra, b1, b2, rb, False, out)
        if pair_cylinder[pair]:
            # the capsule around a cylinder contains it: farther than the margin from the
            # capsule is farther from the cylinder
            if not out[0] < margin:
                continue
            valid = not pair_coal[pair] and capsule_distance_kernel(
                a1, a2, ra, b1, b2, rb, True, out
            )
        if not valid:
            hand_back[h] = pair
            h += 1
            continue
        if not out[0] < margin:
            continue
        indices[k] = pair
        distances[k] = out[0]
        for r in range(3):
            points_link[k, r] = out[1 + r]
            points_other[k, r] = out[4 + r]
            normals[k, r] = out[7 + r]
        k += 1
    return k, h


@njit(cache=True)
def jacobian_kernel(
    rotation: np.ndarray,
    translation: np.ndarray,
    kinds: np.ndarray,
    idx_v: np.ndarray,
    jacobian: np.ndarray,
) -> None:
    """World-frame Jacobian of every dof, as ``pin.computeJointJacobians`` fills ``data.J``.

    Column of a dof = oMi · S (the joint's motion subspace moved to the world, linear part at
    the world origin): [p × a; a] for a rotation about the world axis a through p (revolute,
    and the angular dofs of spherical and free-flyer joints, a = a column of R), [R e_k; 0]
    for a free-flyer's translations (body-frame velocity).

    Args:
        rotation: World rotation of each joint, (njoints, 3, 3) (:func:`placements_kernel`).
        translation: World position of each joint in [m], (njoints, 3).
        kinds: ``JOINT_*`` kind of each joint, (njoints,) int.
        idx_v: First velocity index of each joint, (njoints,) int.
        jacobian: Output, (6, nv).
    """
    for i in range(1, kinds.shape[0]):
        kind = kinds[i]
        iv = idx_v[i]
        px, py, pz = translation[i, 0], translation[i, 1], translation[i, 2]
        if kind <= JOINT_RZ:
            first, count, column = kind, 1, iv
        elif kind == JOINT_SPHERICAL:
            first, count, column = 0, 3, iv
        else:
            for k in range(3):
                jacobian[0, iv + k] = rotation[i, 0, k]
                jacobian[1, iv + k] = rotation[i, 1, k]
                jacobian[2, iv + k] = rotation[i, 2, k]
                jacobian[3, iv + k] = 0.0
                jacobian[4, iv + k] = 0.0
                jacobian[5, iv + k] = 0.0
            first, count, column = 0, 3, iv + 3
        for k in range(count):
            ax, ay, az = (
                rotation[i, 0, first + k],
                rotation[i, 1, first + k],
                rotation[i, 2, first + k],
            )
            jacobian[0, column + k] = py * az - pz * ay
            jacobian[1, column + k] = pz * ax - px * az
            jacobian[2, column + k] = px * ay - py * ax
            jacobian[3, column + k] = ax
            jacobian[4, column + k] = ay
            jacobian[5, column + k] = az


#: Outcomes of :func:`stage_contact_kernel` other than a count of contacts (all < 0).
STAGE_HAND_BACK = -1  # a pair needs coal, a normal may be degenerate, or q is not a valid pose


@njit(cache=True)
def stage_contact_kernel(
    q: np.ndarray,
    v: np.ndarray,
    quaternions: np.ndarray,
    parents: np.ndarray,
    kinds: np.ndarray,
    idx_q: np.ndarray,
    idx_v: np.ndarray,
    joint_rotation: np.ndarray,
    joint_translation: np.ndarray,
    rotation: np.ndarray,
    translation: np.ndarray,
    jacobian: np.ndarray,
    geometry_joint: np.ndarray,
    geometry_axis_local: np.ndarray,
    geometry_centre_local: np.ndarray,
    half_lengths: np.ndarray,
    pair_geometries: np.ndarray,
    pair_radii: np.ndarray,
    pair_cylinder: np.ndarray,
    pair_coal: np.ndarray,
    margin: float,
    indices: np.ndarray,
    distances: np.ndarray,
    points_link: np.ndarray,
    points_other: np.ndarray,
    normals: np.ndarray,
    hand_back: np.ndarray,
    fixed: np.ndarray,
    relative_support: np.ndarray,
    link_radius: np.ndarray,
    laws: np.ndarray,
    on_object: np.ndarray,
    object_pairs: np.ndarray,
    object_geometry: int,
    face_axis: np.ndarray,
    face_centre: np.ndarray,
    face_threshold: np.ndarray,
    stored_speed: np.ndarray,
    impact_speed_floor: float,
    regularisation_velocity: float,
    object_centre: np.ndarray,
    rows: np.ndarray,
    contact_rows: np.ndarray,
    needs_normal: np.ndarray,
    tau: np.ndarray,
    wrench: np.ndarray,
    near_count: np.ndarray,
) -> int:
    """τ_c and the object's wrench at (q, v) in one call: the forces of an RK4 stage.

    :func:`placements_kernel`, :func:`jacobian_kernel`, :func:`narrow_phase_kernel` and
    :func:`contact_kernel` in sequence, with the free object's end-face frame and centre
    taken from the same placements: what :meth:`hrsm.contact.ContactModel.evaluate` computes
    for the closed-form narrow phase, without Pinocchio's data or a Python record.

    Args:
        q: World configuration, (nq,).
        v: World velocity, (nv,).
        quaternions: First index of every quaternion in q, (n,) int.
        parents: As for :func:`placements_kernel`.
        kinds: As for :func:`placements_kernel`.
        idx_q: As for :func:`placements_kernel`.
        idx_v: As for :func:`jacobian_kernel`.
        joint_rotation: As for :func:`placements_kernel`.
        joint_translation: As for :func:`placements_kernel`.
        rotation: Work array, (njoints, 3, 3).
        translation: Work array, (njoints, 3).
        jacobian: Work array, (6, nv): the world-frame Jacobian at q.
        geometry_joint: As for :func:`narrow_phase_kernel`.
        geometry_axis_local: As for :func:`narrow_phase_kernel`.
        geometry_centre_local: As for :func:`narrow_phase_kernel`.
        half_lengths: As for :func:`narrow_phase_kernel`.
        pair_geometries: As for :func:`narrow_phase_kernel`.
        pair_radii: As for :func:`narrow_phase_kernel`.
        pair_cylinder: As for :func:`narrow_phase_kernel`.
        pair_coal: As for :func:`narrow_phase_kernel`.
        margin: Contact margin in [m].
        indices: Output, as for :func:`narrow_phase_kernel`.
        distances: Output, as for :func:`narrow_phase_kernel`.
        points_link: Output, as for :func:`narrow_phase_kernel`.
        points_other: Output, as for :func:`narrow_phase_kernel`.
        normals: Output, as for :func:`narrow_phase_kernel`.
        hand_back: Work array of :func:`narrow_phase_kernel`, (n_pairs,) int.
        fixed: Work array (n_pairs,) bool (no normal is repaired here).
        relative_support: As for :func:`contact_kernel`.
        link_radius: As for :func:`contact_kernel`.
        laws: As for :func:`contact_kernel`.
        on_object: As for :func:`contact_kernel`.
        object_pairs: The pairs whose other body is the free object, (m,) int.
        object_geometry: The object's geometry index, or −1 without a free object.
        face_axis: As for :func:`contact_kernel`; the object's rows are written here from
            its placement.
        face_centre: Likewise.
        face_threshold: As for :func:`contact_kernel`.
        stored_speed: As for :func:`contact_kernel`.
        impact_speed_floor: Floor on δ̇⁽⁻⁾ in [m/s].
        regularisation_velocity: v_ε of the friction law in [m/s].
        object_centre: Output, the object's centre in [m], (3,).
        rows: Output, as for :func:`contact_kernel`, (n_pairs, 22).
        contact_rows: Output, as for :func:`contact_kernel`, (n_pairs,) int.
        needs_normal: Work array of :func:`contact_kernel`, (n_pairs,) bool.
        tau: Output, τ_c, (nv,).
        wrench: Output, the object's contact force and moment about its centre, (6,).
        near_count: Output, (1,) int: the number k of pairs within the margin (the first k
            rows of ``indices`` ... ``normals``; rows[:n] and contact_rows[:n] index them).

    Returns:
        The number of contacts n ≥ 0, or :data:`STAGE_HAND_BACK` when the caller must take
        the full path (:meth:`ContactModel.evaluate`): q or v is not finite, a quaternion
        is not unit to 1e-6, a pair needs coal, a contact normal may be degenerate, or τ_c
        is not finite.
    """
    total = 0.0
    for i in range(q.shape[0]):
        total += q[i] * q[i]
    for i in range(v.shape[0]):
        total += v[i] * v[i]
    if not math.isfinite(total):
        return STAGE_HAND_BACK
    for k in range(quaternions.shape[0]):
        i = quaternions[k]
        norm = q[i] * q[i] + q[i + 1] * q[i + 1] + q[i + 2] * q[i + 2] + q[i + 3] * q[i + 3]
        if abs(norm - 1.0) > 1e-6:  # as pin.isNormalized(model, q, 1e-6) would refuse
            return STAGE_HAND_BACK
    placements_kernel(
        q, parents, kinds, idx_q, joint_rotation, joint_translation, rotation, translation
    )
    k, h = narrow_phase_kernel(
        rotation,
        translation,
        geometry_joint,
        geometry_axis_local,
        geometry_centre_local,
        half_lengths,
        pair_geometries,
        pair_radii,
        pair_cylinder,
        pair_coal,
        margin,
        indices,
        distances,
        points_link,
        points_other,
        normals,
        hand_back,
    )
    near_count[0] = k
    if h > 0:
        return STAGE_HAND_BACK
    for j in range(tau.shape[0]):
        tau[j] = 0.0
    for j in range(6):
        wrench[j] = 0.0
    if k == 0:
        return 0
    jacobian_kernel(rotation, translation, kinds, idx_v, jacobian)
    if object_geometry >= 0:
        j = geometry_joint[object_geometry]
        for r in range(3):
            axis = 0.0
            centre = translation[j, r]
            for m in range(3):
                axis += rotation[j, r, m] * geometry_axis_local[object_geometry, m]
                centre += rotation[j, r, m] * geometry_centre_local[object_geometry, m]
            for p in range(object_pairs.shape[0]):
                face_axis[object_pairs[p], r] = axis
                face_centre[object_pairs[p], r] = centre
            object_centre[r] = translation[j, r]
    for r in range(k):
        fixed[r] = False
    n = contact_kernel(
        indices[:k],
        distances[:k],
        points_link[:k],
        points_other[:k],
        normals[:k],
        fixed[:k],
        jacobian,
        v,
        relative_support,
        link_radius,
        laws,
        on_object,
        face_axis,
        face_centre,
        face_threshold,
        stored_speed,
        impact_speed_floor,
        regularisation_velocity,
        object_centre,
        rows,
        contact_rows,
        needs_normal,
        tau,
        wrench,
    )
    if n < 0:
        return STAGE_HAND_BACK
    total = 0.0
    for j in range(tau.shape[0]):
        total += tau[j] * tau[j]
    if not math.isfinite(total):  # a non-finite force: the full path names it
        return STAGE_HAND_BACK
    return n


# Packed arguments of stage_contact_kernel: numba unboxes every array argument on each call
# (~0.1 µs apiece, ~5 µs for its 47 arguments against ~7 µs of work), so the simulator's
# four calls a step pass the constant tables and the work arrays as a few flat buffers.
#: Header of the packed integer table: njoints, ngeoms, n_pairs, n_object_pairs,
#: n_quaternions, the object's geometry index (−1 without one).
_HEADER = 6


def pack_stage_tables(
    parents: np.ndarray,
    kinds: np.ndarray,
    idx_q: np.ndarray,
    idx_v: np.ndarray,
    geometry_joint: np.ndarray,
    pair_geometries: np.ndarray,
    object_pairs: np.ndarray,
    quaternions: np.ndarray,
    object_geometry: int,
    pair_cylinder: np.ndarray,
    pair_coal: np.ndarray,
    on_object: np.ndarray,
    joint_rotation: np.ndarray,
    joint_translation: np.ndarray,
    geometry_axis_local: np.ndarray,
    geometry_centre_local: np.ndarray,
    half_lengths: np.ndarray,
    pair_radii: np.ndarray,
    relative_support: np.ndarray,
    link_radius: np.ndarray,
    laws: np.ndarray,
    face_threshold: np.ndarray,
    margin: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The constant tables of :func:`stage_contact_kernel` as three flat arrays (copies).

    Every argument is as for :func:`stage_contact_kernel` (``object_pairs`` and
    ``object_geometry`` included), packed in this order.

    Returns:
        (ints, flags, floats) for :func:`packed_stage_contact_kernel`: int64, bool and
        float64, one dimension each.
    """
    header = [
        len(parents),
        len(geometry_joint),
        len(pair_cylinder),
        len(object_pairs),
        len(quaternions),
        object_geometry,
    ]
    ints = np.concatenate(
        [
            np.asarray(part, dtype=np.int64).reshape(-1)
            for part in (
                header,
                parents,
                kinds,
                idx_q,
                idx_v,
                geometry_joint,
                pair_geometries,
                object_pairs,
                quaternions,
            )
        ]
    )
    flags = np.concatenate(
        [np.asarray(part, dtype=bool).reshape(-1) for part in (pair_cylinder, pair_coal, on_object)]
    )
    floats = np.concatenate(
        [
            np.asarray(part, dtype=float).reshape(-1)
            for part in (
                joint_rotation,
                joint_translation,
                geometry_axis_local,
                geometry_centre_local,
                half_lengths,
                pair_radii,
                relative_support,
                link_radius,
                laws,
                face_threshold,
                [margin],
            )
        ]
    )
    return ints, flags, floats


def stage_work_arrays(
    njoints: int, n_pairs: int, nv: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """The work buffers of :func:`packed_stage_contact_kernel` and named views into them.

    Returns:
        (work, int_work, bool_work, views): the float64, int64 and bool buffers, and the
        views ``indices``, ``distances``, ``points_link``, ``points_other``, ``normals``
        (the near pairs), ``rows``, ``contact_rows``, ``object_centre``, ``tau``,
        ``wrench``, ``near_count`` (the outputs the caller reads).
    """
    sizes = [njoints * 9, njoints * 3, 6 * nv, n_pairs, 3 * n_pairs, 3 * n_pairs, 3 * n_pairs]
    sizes += [n_pairs * len(ROW_COLUMNS), 3, nv, 6]
    work = np.zeros(sum(sizes))
    int_work = np.zeros(3 * n_pairs + 1, dtype=np.int64)
    bool_work = np.zeros(2 * n_pairs, dtype=bool)
    offsets = np.cumsum([0, *sizes])
    names = ("rotation", "translation", "jacobian", "distances", "points_link")
    names += ("points_other", "normals", "rows", "object_centre", "tau", "wrench")
    shapes = {
        "points_link": (n_pairs, 3),
        "points_other": (n_pairs, 3),
        "normals": (n_pairs, 3),
        "rows": (n_pairs, len(ROW_COLUMNS)),
    }
    views = {
        name: work[offsets[i] : offsets[i + 1]].reshape(shapes.get(name, (-1,)))
        for i, name in enumerate(names)
    }
    views["indices"] = int_work[:n_pairs]
    views["contact_rows"] = int_work[2 * n_pairs : 3 * n_pairs]
    views["near_count"] = int_work[3 * n_pairs :]
    return work, int_work, bool_work, views


@njit(cache=True)
def packed_stage_contact_kernel(
    q: np.ndarray,
    v: np.ndarray,
    ints: np.ndarray,
    flags: np.ndarray,
    floats: np.ndarray,
    work: np.ndarray,
    int_work: np.ndarray,
    bool_work: np.ndarray,
    face_axis: np.ndarray,
    face_centre: np.ndarray,
    stored_speed: np.ndarray,
    impact_speed_floor: float,
    regularisation_velocity: float,
) -> int:
    """:func:`stage_contact_kernel` on the buffers of :func:`pack_stage_tables` and friends.

    The views of :func:`pack_stage_tables`' and :func:`stage_work_arrays`' buffers are taken
    here, in the order they were packed.

    Args:
        q: World configuration, (nq,).
        v: World velocity, (nv,).
        ints: Packed integer tables.
        flags: Packed boolean tables.
        floats: Packed float tables.
        work: Float work buffer (outputs included).
        int_work: Integer work buffer.
        bool_work: Boolean work buffer.
        face_axis: As for :func:`stage_contact_kernel`.
        face_centre: As for :func:`stage_contact_kernel`.
        stored_speed: As for :func:`stage_contact_kernel`.
        impact_speed_floor: As for :func:`stage_contact_kernel`.
        regularisation_velocity: As for :func:`stage_contact_kernel`.

    Returns:
        As :func:`stage_contact_kernel`.
    """
    nj, ng, npairs = ints[0], ints[1], ints[2]
    m, nqq, object_geometry = ints[3], ints[4], ints[5]
    nv = v.shape[0]
    o = _HEADER
    parents = ints[o : o + nj]
    kinds = ints[o + nj : o + 2 * nj]
    idx_q = ints[o + 2 * nj : o + 3 * nj]
    idx_v = ints[o + 3 * nj : o + 4 * nj]
    o += 4 * nj
    geometry_joint = ints[o : o + ng]
    o += ng
    pair_geometries = ints[o : o + 2 * npairs].reshape((npairs, 2))
    o += 2 * npairs
    object_pairs = ints[o : o + m]
    quaternions = ints[o + m : o + m + nqq]
    pair_cylinder = flags[:npairs]
    pair_coal = flags[npairs : 2 * npairs]
    on_object = flags[2 * npairs : 3 * npairs]
    o = 0
    joint_rotation = floats[o : o + 9 * nj].reshape((nj, 3, 3))
    o += 9 * nj
    joint_translation = floats[o : o + 3 * nj].reshape((nj, 3))
    o += 3 * nj
    axis_local = floats[o : o + 3 * ng].reshape((ng, 3))
    o += 3 * ng
    centre_local = floats[o : o + 3 * ng].reshape((ng, 3))
    o += 3 * ng
    half_lengths = floats[o : o + ng]
    o += ng
    pair_radii = floats[o : o + 2 * npairs].reshape((npairs, 2))
    o += 2 * npairs
    relative_support = floats[o : o + npairs * nv].reshape((npairs, nv))
    o += npairs * nv
    link_radius = floats[o : o + npairs]
    o += npairs
    laws = floats[o : o + 8 * npairs].reshape((npairs, 8))
    o += 8 * npairs
    face_threshold = floats[o : o + npairs]
    o += npairs
    margin = floats[o]
    o = 0
    rotation = work[o : o + 9 * nj].reshape((nj, 3, 3))
    o += 9 * nj
    translation = work[o : o + 3 * nj].reshape((nj, 3))
    o += 3 * nj
    jacobian = work[o : o + 6 * nv].reshape((6, nv))
    o += 6 * nv
    distances = work[o : o + npairs]
    o += npairs
    points_link = work[o : o + 3 * npairs].reshape((npairs, 3))
    o += 3 * npairs
    points_other = work[o : o + 3 * npairs].reshape((npairs, 3))
    o += 3 * npairs
    normals = work[o : o + 3 * npairs].reshape((npairs, 3))
    o += 3 * npairs
    n_columns = 22
    rows = work[o : o + n_columns * npairs].reshape((npairs, n_columns))
    o += n_columns * npairs
    object_centre = work[o : o + 3]
    tau = work[o + 3 : o + 3 + nv]
    wrench = work[o + 3 + nv : o + 9 + nv]
    indices = int_work[:npairs]
    hand_back = int_work[npairs : 2 * npairs]
    contact_rows = int_work[2 * npairs : 3 * npairs]
    near_count = int_work[3 * npairs : 3 * npairs + 1]
    fixed = bool_work[:npairs]
    needs_normal = bool_work[npairs : 2 * npairs]
    return stage_contact_kernel(
        q,
        v,
        quaternions,
        parents,
        kinds,
        idx_q,
        idx_v,
        joint_rotation,
        joint_translation,
        rotation,
        translation,
        jacobian,
        geometry_joint,
        axis_local,
        centre_local,
        half_lengths,
        pair_geometries,
        pair_radii,
        pair_cylinder,
        pair_coal,
        margin,
        indices,
        distances,
        points_link,
        points_other,
        normals,
        hand_back,
        fixed,
        relative_support,
        link_radius,
        laws,
        on_object,
        object_pairs,
        object_geometry,
        face_axis,
        face_centre,
        face_threshold,
        stored_speed,
        impact_speed_floor,
        regularisation_velocity,
        object_centre,
        rows,
        contact_rows,
        needs_normal,
        tau,
        wrench,
        near_count,
    )
