"""Multi-point contact (paper §3.2): detection, Flores normal force, Stribeck friction.

Where things are:
    * :mod:`~hrsm.contact.segment_distance`: closed-form eq. (8), the test reference;
    * :mod:`~hrsm.contact.geometry`: coal distance queries, :class:`Contact` detection;
    * :mod:`~hrsm.contact.stiffness`: Hertz stiffness K (Table 3);
    * :mod:`~hrsm.contact.normal_force`: Flores force, eqs. (9)-(10);
    * :mod:`~hrsm.contact.friction`: Coulomb-Stribeck friction;
    * :mod:`~hrsm.contact.generalized`: J_pᵀ f, the object's wrench, force-sensor readings;
    * :mod:`~hrsm.contact.kernel`: the hot path compiled with numba (detection, the laws,
      τ_c in one call), held equal to the array laws above by tests;
    * :mod:`~hrsm.contact.model`: :class:`ContactModel`, which ties them together and keeps
      the per-pair first-touch memory.
"""

from hrsm.contact.friction import (
    FRICTION_REGULARISATION_VELOCITY,
    stribeck_friction_coefficient,
    stribeck_friction_force,
)
from hrsm.contact.generalized import (
    GeneralizedContactForce,
    generalized_contact_force,
    link_normal_force,
    point_jacobian_world,
)
from hrsm.contact.geometry import (
    AXIS_DEGENERACY_TOLERANCE,
    CONTACT_MARGIN,
    DISTANCE_TOLERANCE,
    NARROW_PHASE,
    NARROW_PHASES,
    Contact,
    ContactGeometry,
    ContactKind,
    ContactPair,
    NearPairs,
    PairDistance,
    contact_normal,
    detect_contacts,
)
from hrsm.contact.model import ContactEvaluation, ContactMemory, ContactModel
from hrsm.contact.normal_force import IMPACT_SPEED_FLOOR, flores_normal_force, hysteresis_damping
from hrsm.contact.segment_distance import (
    PARALLEL_TOLERANCE,
    SegmentClosestPoints,
    SurfaceDistance,
    capsule_capsule_distance,
    capsule_cylinder_side_distance,
    closest_points_segments,
)
from hrsm.contact.stiffness import effective_radius, hertz_stiffness, self_contact_material

__all__ = [
    "AXIS_DEGENERACY_TOLERANCE",
    "CONTACT_MARGIN",
    "DISTANCE_TOLERANCE",
    "FRICTION_REGULARISATION_VELOCITY",
    "IMPACT_SPEED_FLOOR",
    "NARROW_PHASE",
    "NARROW_PHASES",
    "PARALLEL_TOLERANCE",
    "Contact",
    "ContactEvaluation",
    "ContactGeometry",
    "ContactKind",
    "ContactMemory",
    "ContactModel",
    "ContactPair",
    "GeneralizedContactForce",
    "NearPairs",
    "PairDistance",
    "SegmentClosestPoints",
    "SurfaceDistance",
    "capsule_capsule_distance",
    "capsule_cylinder_side_distance",
    "closest_points_segments",
    "contact_normal",
    "detect_contacts",
    "effective_radius",
    "flores_normal_force",
    "generalized_contact_force",
    "hertz_stiffness",
    "hysteresis_damping",
    "link_normal_force",
    "point_jacobian_world",
    "self_contact_material",
    "stribeck_friction_coefficient",
    "stribeck_friction_force",
]
