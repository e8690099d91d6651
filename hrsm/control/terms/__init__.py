"""The terms of eq. (64), one file each; :class:`~hrsm.control.PaperController` sums them."""

from hrsm.control.terms.attitude import BaseAttitudeTerm
from hrsm.control.terms.avoidance import ObstacleAvoidanceTerm, SelfCollisionTerm
from hrsm.control.terms.base import ClosestPointBatch, Term
from hrsm.control.terms.object_transport import ObjectTransportTerm
from hrsm.control.terms.segments import SegmentsTerm

__all__ = [
    "BaseAttitudeTerm",
    "ClosestPointBatch",
    "ObjectTransportTerm",
    "ObstacleAvoidanceTerm",
    "SegmentsTerm",
    "SelfCollisionTerm",
    "Term",
]
