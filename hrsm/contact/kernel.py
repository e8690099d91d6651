"""The contact hot path, compiled with numba: one call per contact evaluation.

A world's contact evaluation is a law in the (Params, Work) shape:

* :class:`NarrowPhaseTables` (the kinematic tree and the pairs' shapes, built once by
  :class:`hrsm.contact.ContactGeometry`) and :class:`ContactParams` (those tables plus the
  per-pair laws and the frame/joint index tables, built once by
  :class:`hrsm.contact.ContactModel`);
* :class:`NarrowPhaseWork` and :class:`ContactWork`: the buffers and per-call outputs;
* the compiled steps, each ``(params, work, …)``:

  - :func:`placements`: every joint's world placement (oMi), as Pinocchio's forward
    kinematics;
  - :func:`joint_jacobian`: the world-frame Jacobian of every dof, as ``data.J``;
  - :func:`narrow_phase`: the pairs within the margin by the closed form of eq. (8), the
    pairs it does not cover listed for coal;
  - :func:`contact_forces`: every contact's kinematics, the Flores normal force (eqs.
    (9)-(10)), the regularised Coulomb-Stribeck friction, τ_c = Σ_c m_c ∘ (Jᵀ [F_c; p_c ×
    F_c]) and the free object's wrench;
  - :func:`contact_step`: the four in sequence at (q, v), the forces of an RK4 stage.

The readable numpy forms, with the same signatures, are ``tests/reference/contact.py``
(``tests/test_kernels_contact.py`` holds them equal to 1e-12).

:func:`contact_step` derives the placements (oMi) and ``data.J`` itself
(:func:`placements`, :func:`joint_jacobian`) rather than calling
``pin.computeJointJacobians``: Pinocchio's pass is faster, but its placements are SE3 objects
that compiled code can only read through a per-joint Python read-back, which costs many
times the compiled kinematics (``benchmarks/bench_contact.py`` times both:
``compiled_placements_and_jacobian``, ``pin_joint_jacobians_and_placements_read_back``).
:meth:`hrsm.contact.ContactModel.evaluate`, which calls Pinocchio anyway, reads its
``data.J``.

The compiled code is cached on disk (``@njit(cache=True)``), in the folder
:func:`hrsm.jit.numba_cache_dir` chooses (re-exported here).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from hrsm.jit import njit, numba_cache_dir
from hrsm.primitives import rotation_of_quaternion, segment_closest_parameters

__all__ = [
    "JOINT_FREE_FLYER",
    "JOINT_RX",
    "JOINT_RY",
    "JOINT_RZ",
    "JOINT_SPHERICAL",
    "JOINT_UNSUPPORTED",
    "LAW_COLUMNS",
    "ROW_COLUMNS",
    "STAGE_HAND_BACK",
    "ContactParams",
    "ContactWork",
    "NarrowPhaseTables",
    "NarrowPhaseWork",
    "capsule_distance_kernel",
    "contact_forces",
    "contact_step",
    "contact_work",
    "joint_jacobian",
    "narrow_phase",
    "narrow_phase_work",
    "numba_cache_dir",
    "placements",
]


#: Columns of the per-pair law table: Hertz stiffness of a lateral and of an end-face contact
#: [N/m^n], restitution Cr, exponent n, μd, μs, Stribeck velocity v_s [m/s], exponent δs.
LAW_COLUMNS = ("K_curved", "K_flat", "Cr", "n", "mu_d", "mu_s", "v_s", "delta_s")
#: Columns of a contact row written by :func:`contact_forces` (world frame, SI units).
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

#: Joint kinds of :func:`placements` (the joints hrsm builds); ``JOINT_UNSUPPORTED`` marks a
#: joint the compiled kinematics do not cover (coal's narrow phase only).
JOINT_RX, JOINT_RY, JOINT_RZ, JOINT_SPHERICAL, JOINT_FREE_FLYER = 0, 1, 2, 3, 4
JOINT_UNSUPPORTED = -1
#: The outcome of :func:`contact_step` other than a count of contacts: the caller must take
#: the full path (:meth:`hrsm.contact.ContactModel.evaluate`).
STAGE_HAND_BACK = -1


class NarrowPhaseTables(NamedTuple):
    """The kinematic tree and the pairs' shapes: what :func:`narrow_phase` reads. Frozen.

    Attributes:
        parents: Parent joint of each joint, (njoints,) int (joint 0 is the universe).
        kinds: ``JOINT_*`` kind of each joint, (njoints,) int.
        idx_q: First configuration index of each joint, (njoints,) int.
        joint_rotation: Rotation of ``model.jointPlacements``, (njoints, 3, 3).
        joint_translation: Translation of ``model.jointPlacements`` in [m], (njoints, 3).
        geometry_joint: Parent joint of each geometry object, (ngeoms,) int.
        axis_local: Its axis (local z of its placement) in its joint's frame, (ngeoms, 3).
        centre_local: Its centre in its joint's frame in [m], (ngeoms, 3).
        half_lengths: Half its axis length in [m], (ngeoms,).
        pair_geometries: Link and other geometry of each pair, (n_pairs, 2) int.
        pair_radii: Link and other radius of each pair in [m], (n_pairs, 2).
        pair_cylinder: Whether the other body of each pair is a cylinder, (n_pairs,) bool.
        pair_coal: Pairs always handed to coal when their bounding spheres are within the
            margin, (n_pairs,) bool.
        margin: Contact margin in [m].
    """

    parents: np.ndarray
    kinds: np.ndarray
    idx_q: np.ndarray
    joint_rotation: np.ndarray
    joint_translation: np.ndarray
    geometry_joint: np.ndarray
    axis_local: np.ndarray
    centre_local: np.ndarray
    half_lengths: np.ndarray
    pair_geometries: np.ndarray
    pair_radii: np.ndarray
    pair_cylinder: np.ndarray
    pair_coal: np.ndarray
    margin: float


class NarrowPhaseWork(NamedTuple):
    """The buffers and outputs of :func:`placements` and :func:`narrow_phase`.

    Attributes:
        rotation: World rotation of each joint, (njoints, 3, 3).
        translation: World position of each joint in [m], (njoints, 3).
        indices: The near pairs, (n_pairs,) int (first k used).
        distances: Their signed distances in [m], (n_pairs,).
        points_link: Witness points on the links in [m], world frame, (n_pairs, 3).
        points_other: Witness points on the other bodies in [m], (n_pairs, 3).
        normals: Normals from the other body into the link, (n_pairs, 3).
        hand_back: The pairs coal must compute, (n_pairs,) int (first h used).
    """

    rotation: np.ndarray
    translation: np.ndarray
    indices: np.ndarray
    distances: np.ndarray
    points_link: np.ndarray
    points_other: np.ndarray
    normals: np.ndarray
    hand_back: np.ndarray


def _extended(name: str, base: type, fields: dict[str, type], doc: str) -> type:
    """A NamedTuple ``name`` with ``base``'s fields then ``fields`` (a kernel reads both)."""
    extended = NamedTuple(name, [*base.__annotations__.items(), *fields.items()])
    extended.__doc__ = doc
    return extended


_ARRAY = np.ndarray
ContactParams = _extended(
    "ContactParams",
    NarrowPhaseTables,
    dict(
        idx_v=_ARRAY,
        quaternions=_ARRAY,
        relative_support=_ARRAY,
        link_radius=_ARRAY,
        laws=_ARRAY,
        on_object=_ARRAY,
        object_pairs=_ARRAY,
        object_geometry=int,
        face_threshold=_ARRAY,
        impact_speed_floor=float,
        regularisation_velocity=float,
    ),
    """Everything constant of a world's contact evaluation. Frozen; built by the ContactModel.

    The fields of :class:`NarrowPhaseTables` (same names, same arrays), then:

    Attributes:
        idx_v: First velocity index of each joint, (njoints,) int.
        quaternions: First index of every quaternion in q, (n,) int.
        relative_support: m = s_link − s_other of every pair, (n_pairs, nv).
        link_radius: The link capsule's radius of every pair in [m], (n_pairs,).
        laws: Per-pair law table, (n_pairs, 8), columns :data:`LAW_COLUMNS`.
        on_object: Whether the other body of each pair is the free object, (n_pairs,) bool.
        object_pairs: The pairs whose other body is the free object, (m,) int.
        object_geometry: The object's geometry index, or −1 without a free object.
        face_threshold: |axial coordinate| of a witness point from which it is on an end
            face, in [m], (n_pairs,); inf for a capsule.
        impact_speed_floor: Floor on δ̇⁽⁻⁾ in [m/s].
        regularisation_velocity: v_ε of the friction law in [m/s] (also the sticking
            threshold).
    """,
)
ContactWork = _extended(
    "ContactWork",
    NarrowPhaseWork,
    dict(
        jacobian=_ARRAY,
        fixed=_ARRAY,
        needs_normal=_ARRAY,
        face_axis=_ARRAY,
        face_centre=_ARRAY,
        object_centre=_ARRAY,
        stored_speed=_ARRAY,
        rows=_ARRAY,
        contact_rows=_ARRAY,
        near_count=_ARRAY,
        tau=_ARRAY,
        wrench=_ARRAY,
    ),
    """The buffers, run-time state and outputs of a contact evaluation.

    The fields of :class:`NarrowPhaseWork` (the near pairs: k rows, read by
    :func:`contact_forces`), then:

    Attributes:
        jacobian: World-frame Jacobian of every dof, (6, nv) (:func:`joint_jacobian`).
        fixed: Near rows whose normal was repaired by the caller (used as is), (n_pairs,)
            bool.
        needs_normal: Output, near rows whose normal the caller must repair, (n_pairs,) bool.
        face_axis: Unit axis of the other cylinder of each pair, world frame, (n_pairs, 3)
            (the object's rows rewritten from its placement).
        face_centre: Its centre in [m], (n_pairs, 3).
        object_centre: The free object's centre in [m], (3,).
        stored_speed: Remembered impact speed δ̇⁽⁻⁾ of each pair in [m/s], (n_pairs,); < 0
            where the pair has none (first touch: this state's δ̇, floored).
        rows: Output, one row per contact, (n_pairs, 22), columns :data:`ROW_COLUMNS`.
        contact_rows: Output, the near row of each contact, (n_pairs,) int.
        near_count: Output, (1,) int: the number k of near pairs of :func:`contact_step`.
        tau: Output, τ_c in joint space, (nv,).
        wrench: Output, the object's contact force [N] and moment about its centre [N m],
            world frame, (6,).
    """,
)


def narrow_phase_work(njoints: int, n_pairs: int) -> NarrowPhaseWork:
    """Zeroed buffers of :func:`narrow_phase` for a tree of ``njoints`` and ``n_pairs`` pairs."""
    return NarrowPhaseWork(
        rotation=np.zeros((njoints, 3, 3)),
        translation=np.zeros((njoints, 3)),
        indices=np.zeros(n_pairs, dtype=np.int64),
        distances=np.zeros(n_pairs),
        points_link=np.zeros((n_pairs, 3)),
        points_other=np.zeros((n_pairs, 3)),
        normals=np.zeros((n_pairs, 3)),
        hand_back=np.zeros(n_pairs, dtype=np.int64),
    )


def contact_work(
    njoints: int, n_pairs: int, nv: int, face_axis: np.ndarray, face_centre: np.ndarray
) -> ContactWork:
    """Zeroed buffers of :func:`contact_step`; ``face_axis``/``face_centre`` copied in."""
    return ContactWork(
        *narrow_phase_work(njoints, n_pairs),
        jacobian=np.zeros((6, nv)),
        fixed=np.zeros(n_pairs, dtype=bool),
        needs_normal=np.zeros(n_pairs, dtype=bool),
        face_axis=np.array(face_axis, dtype=float).reshape(n_pairs, 3),
        face_centre=np.array(face_centre, dtype=float).reshape(n_pairs, 3),
        object_centre=np.zeros(3),
        stored_speed=np.full(n_pairs, -1.0),
        rows=np.zeros((n_pairs, len(ROW_COLUMNS))),
        contact_rows=np.zeros(n_pairs, dtype=np.int64),
        near_count=np.zeros(1, dtype=np.int64),
        tau=np.zeros(nv),
        wrench=np.zeros(6),
    )


@njit(cache=True)
def placements(params, work, q: np.ndarray) -> None:
    """Forward kinematics: every joint's placement in the world, oMi = oMi[parent] liMi.

    liMi = jointPlacement · M_joint(q), as Pinocchio computes it, for revolute joints about
    x, y, z, spherical and free-flyer joints (quaternions [x, y, z, w], unit). Writes
    ``work.rotation`` (njoints, 3, 3) and ``work.translation`` (njoints, 3) [m].

    Args:
        params: :class:`NarrowPhaseTables` or :class:`ContactParams` (its struct).
        work: :class:`NarrowPhaseWork` or :class:`ContactWork` (its struct).
        q: Configuration, (nq,).
    """
    parents, kinds, idx_q = params.parents, params.kinds, params.idx_q
    joint_rotation, joint_translation = params.joint_rotation, params.joint_translation
    rotation, translation = work.rotation, work.translation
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
            rotation_of_quaternion((q[iq], q[iq + 1], q[iq + 2], q[iq + 3]), local)
        else:
            rotation_of_quaternion((q[iq + 3], q[iq + 4], q[iq + 5], q[iq + 6]), local)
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
def joint_jacobian(params, work) -> None:
    """World-frame Jacobian of every dof into ``work.jacobian``, as Pinocchio's ``data.J``.

    Column of a dof = oMi · S (the joint's motion subspace moved to the world, linear part at
    the world origin): [p × a; a] for a rotation about the world axis a through p (revolute,
    and the angular dofs of spherical and free-flyer joints, a = a column of R), [R e_k; 0]
    for a free-flyer's translations (body-frame velocity). Reads the placements of
    :func:`placements`.

    Args:
        params: :class:`ContactParams` (its struct).
        work: :class:`ContactWork` (its struct).
    """
    kinds, idx_v = params.kinds, params.idx_v
    rotation, translation, jacobian = work.rotation, work.translation, work.jacobian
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

    The closest points of the axes by :func:`hrsm.primitives.segment_closest_parameters`
    (axes of positive length), the surface points r_A and r_B off them along the normal.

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
        cylinder, :func:`hrsm.geometry.capsule_cylinder_side_distance` is valid too and equal.
    """
    d1x, d1y, d1z = a2[0] - a1[0], a2[1] - a1[1], a2[2] - a1[2]
    d2x, d2y, d2z = b2[0] - b1[0], b2[1] - b1[1], b2[2] - b1[2]
    s, t = segment_closest_parameters(
        (d1x, d1y, d1z), (d2x, d2y, d2z), (a1[0] - b1[0], a1[1] - b1[1], a1[2] - b1[2])
    )
    pax, pay, paz = a1[0] + s * d1x, a1[1] + s * d1y, a1[2] + s * d1z
    pbx, pby, pbz = b1[0] + t * d2x, b1[1] + t * d2y, b1[2] + t * d2z
    dx, dy, dz = pax - pbx, pay - pby, paz - pbz
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    valid = length > 0.0
    if cylinder:
        # the closed form is the distance to the infinite cylinder: exact when the whole
        # capsule lies between the planes of the end faces (then no face can be nearer)
        half = 0.5 * math.sqrt(d2x * d2x + d2y * d2y + d2z * d2z)
        cx, cy, cz = 0.5 * (b1[0] + b2[0]), 0.5 * (b1[1] + b2[1]), 0.5 * (b1[2] + b2[2])
        inside = half > 0.0
        if inside:
            u1 = ((a1[0] - cx) * d2x + (a1[1] - cy) * d2y + (a1[2] - cz) * d2z) / (2.0 * half)
            u2 = ((a2[0] - cx) * d2x + (a2[1] - cy) * d2y + (a2[2] - cz) * d2z) / (2.0 * half)
            inside = max(abs(u1), abs(u2)) + radius_a < half
        valid = valid and inside and 0.0 < t < 1.0
    if length > 0.0:
        nx, ny, nz = dx / length, dy / length, dz / length
    else:
        nx = ny = nz = math.nan
    out[0] = length - radius_a - radius_b
    out[1], out[2], out[3] = pax - radius_a * nx, pay - radius_a * ny, paz - radius_a * nz
    out[4], out[5], out[6] = pbx + radius_b * nx, pby + radius_b * ny, pbz + radius_b * nz
    out[7], out[8], out[9] = nx, ny, nz
    return valid


@njit(cache=True)
def narrow_phase(params, work) -> tuple[int, int]:
    """The pairs within the margin by the closed form of eq. (8), every pair, in pair order.

    Each geometry's axis segment is placed from its joint's placement (:func:`placements`);
    pairs whose bounding spheres are farther apart than the margin are skipped, and so are
    cylinder pairs whose enclosing capsule is; the others get :func:`capsule_distance_kernel`.
    Pairs the closed form does not cover (a cylinder's end face or rim, intersecting axes)
    are listed in ``work.hand_back`` for coal. Writes the first k rows of ``work.indices``,
    ``distances``, ``points_link``, ``points_other``, ``normals``.

    Args:
        params: :class:`NarrowPhaseTables` or :class:`ContactParams` (its struct).
        work: :class:`NarrowPhaseWork` or :class:`ContactWork` (its struct).

    Returns:
        (k, h): the number of near pairs and of pairs handed back.
    """
    rotation, translation = work.rotation, work.translation
    geometry_joint, half_lengths = params.geometry_joint, params.half_lengths
    axis_local, centre_local = params.axis_local, params.centre_local
    pair_geometries, pair_radii = params.pair_geometries, params.pair_radii
    pair_cylinder, pair_coal, margin = params.pair_cylinder, params.pair_coal, params.margin
    indices, distances, normals = work.indices, work.distances, work.normals
    points_link, points_other, hand_back = work.points_link, work.points_other, work.hand_back
    n_geometries = geometry_joint.shape[0]
    ends = np.empty((n_geometries, 2, 3))
    centres = np.empty((n_geometries, 3))
    for g in range(n_geometries):
        j = geometry_joint[g]
        for r in range(3):
            c = translation[j, r]
            a = 0.0
            for k in range(3):
                c += rotation[j, r, k] * centre_local[g, k]
                a += rotation[j, r, k] * axis_local[g, k]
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
def contact_forces(params, work, k: int, jacobian: np.ndarray, v: np.ndarray) -> int:
    """Contacts, forces and τ_c of the k near pairs of ``work``, in one pass. Eqs. (9)-(10).

    Reads the near rows ``work.indices[:k]`` … ``work.normals[:k]`` (coal's or the closed
    form's signed distances, witness points and normals; a normal where ``work.fixed`` is a
    repaired unit normal used as is), ``work.stored_speed``, ``face_axis``, ``face_centre``
    and ``object_centre``; writes ``work.rows`` (:data:`ROW_COLUMNS`), ``contact_rows``,
    ``needs_normal``, ``tau`` and ``wrench``. Rows whose normal may be degenerate (not unit,
    or penetrating deeper than the link's radius: the axes may intersect) are flagged in
    ``needs_normal`` and nothing else is written.

    Args:
        params: :class:`ContactParams` (its struct).
        work: :class:`ContactWork` (its struct).
        k: The number of near rows.
        jacobian: World-frame Jacobian of every dof, (6, nv): Pinocchio's ``data.J`` or
            ``work.jacobian``.
        v: World velocity, (nv,).

    Returns:
        The number of contacts n ≥ 0 (rows[:n]), or −(number of rows to repair) < 0.
    """
    indices, distances, normals = work.indices, work.distances, work.normals
    points_link, points_other, fixed = work.points_link, work.points_other, work.fixed
    needs_normal, link_radius = work.needs_normal, params.link_radius
    relative_support, laws, on_object = params.relative_support, params.laws, params.on_object
    face_axis, face_centre, face_threshold = work.face_axis, work.face_centre, params.face_threshold
    stored_speed, impact_speed_floor = work.stored_speed, params.impact_speed_floor
    regularisation_velocity = params.regularisation_velocity
    rows, contact_rows, tau, wrench = work.rows, work.contact_rows, work.tau, work.wrench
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
    cx, cy, cz = work.object_centre[0], work.object_centre[1], work.object_centre[2]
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
def contact_step(params, work, q: np.ndarray, v: np.ndarray) -> int:
    """τ_c and the object's wrench at (q, v) in one call: the forces of an RK4 stage.

    :func:`placements`, :func:`narrow_phase`, :func:`joint_jacobian` and
    :func:`contact_forces` in sequence, with the free object's end-face frame and centre
    taken from the same placements: what :meth:`hrsm.contact.ContactModel.evaluate` computes
    for the closed-form narrow phase, without Pinocchio's data or a Python record. Writes
    ``work.near_count[0]`` = k and every output of :func:`contact_forces`.

    Args:
        params: :class:`ContactParams` (its struct).
        work: :class:`ContactWork` (its struct).
        q: World configuration, (nq,).
        v: World velocity, (nv,).

    Returns:
        The number of contacts n ≥ 0, or :data:`STAGE_HAND_BACK` when the caller must take
        the full path: q or v is not finite, a quaternion is not unit to 1e-6, a pair needs
        coal, a contact normal may be degenerate, or τ_c is not finite.
    """
    total = 0.0
    for i in range(q.shape[0]):
        total += q[i] * q[i]
    for i in range(v.shape[0]):
        total += v[i] * v[i]
    if not math.isfinite(total):
        return STAGE_HAND_BACK
    quaternions = params.quaternions
    for k in range(quaternions.shape[0]):
        i = quaternions[k]
        norm = q[i] * q[i] + q[i + 1] * q[i + 1] + q[i + 2] * q[i + 2] + q[i + 3] * q[i + 3]
        if abs(norm - 1.0) > 1e-6:  # as pin.isNormalized(model, q, 1e-6) would refuse
            return STAGE_HAND_BACK
    placements(params, work, q)
    k, h = narrow_phase(params, work)
    work.near_count[0] = k
    if h > 0:
        return STAGE_HAND_BACK
    tau, wrench = work.tau, work.wrench
    for j in range(tau.shape[0]):
        tau[j] = 0.0
    for j in range(6):
        wrench[j] = 0.0
    if k == 0:
        return 0
    joint_jacobian(params, work)
    g = params.object_geometry
    if g >= 0:
        rotation, translation = work.rotation, work.translation
        object_pairs, face_axis, face_centre = params.object_pairs, work.face_axis, work.face_centre
        j = params.geometry_joint[g]
        for r in range(3):
            axis = 0.0
            centre = translation[j, r]
            for m in range(3):
                axis += rotation[j, r, m] * params.axis_local[g, m]
                centre += rotation[j, r, m] * params.centre_local[g, m]
            for p in range(object_pairs.shape[0]):
                face_axis[object_pairs[p], r] = axis
                face_centre[object_pairs[p], r] = centre
            work.object_centre[r] = translation[j, r]
    fixed = work.fixed
    for r in range(k):
        fixed[r] = False
    n = contact_forces(params, work, k, work.jacobian, v)
    if n < 0:
        return STAGE_HAND_BACK
    total = 0.0
    for j in range(tau.shape[0]):
        total += tau[j] * tau[j]
    if not math.isfinite(total):  # a non-finite force: the full path names it
        return STAGE_HAND_BACK
    return n
