"""Multi-point contact (paper §3.2): detection, Flores normal force, Stribeck friction.

Where things are (the closed form of eq. (8) is :mod:`hrsm.geometry`'s, re-exported here):
    * :mod:`~hrsm.contact.geometry`: the distance queries (compiled closed form, coal);
    * :mod:`~hrsm.contact.stiffness`: Hertz stiffness K (Table 3);
    * :mod:`~hrsm.contact.normal_force`: the Flores force, eqs. (9)-(10) (its floor);
    * :mod:`~hrsm.contact.friction`: Coulomb-Stribeck friction (its regularisation);
    * :mod:`~hrsm.contact.generalized`: τ_c (eq. (4)), force-sensor readings;
    * :mod:`~hrsm.contact.kernel`: the laws compiled with numba, in the (Params, Work)
      shape (detection, the forces, τ_c in one call); their numpy forms are
      ``tests/reference/contact.py``;
    * :mod:`~hrsm.contact.model`: :class:`ContactModel`, which ties them together and keeps
      the per-pair first-touch memory.
"""

from hrsm.contact.friction import FRICTION_REGULARISATION_VELOCITY
from hrsm.contact.generalized import GeneralizedContactForce, link_normal_force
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
)
from hrsm.contact.model import ContactEvaluation, ContactMemory, ContactModel
from hrsm.contact.normal_force import IMPACT_SPEED_FLOOR
from hrsm.contact.stiffness import effective_radius, hertz_stiffness, self_contact_material
from hrsm.geometry import (
    PARALLEL_TOLERANCE,
    SegmentClosestPoints,
    SurfaceDistance,
    capsule_capsule_distance,
    capsule_cylinder_side_distance,
    closest_points_segments,
)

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
    "effective_radius",
    "hertz_stiffness",
    "link_normal_force",
    "self_contact_material",
]
