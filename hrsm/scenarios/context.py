"""What the section builders share: the file's name for messages and the named cylinders."""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

from hrsm.errors import HrsmError, ScenarioError
from hrsm.model.world import Cylinder

__all__ = ["BuildContext", "pair"]


def pair(values: Sequence[float]) -> tuple[float, float]:
    """A validated two-entry list (an interval [t0, t1]) as a tuple."""
    first, second = values
    return (first, second)


@dataclass(frozen=True)
class BuildContext:
    """The scenario being built, as its section builders see it.

    Attributes:
        source: The file's name (every error names it).
        cylinders: Obstacles and the object by name (empty until the world is built).
        object_name: The free object's name, or None.
    """

    source: str
    cylinders: Mapping[str, Cylinder] = field(default_factory=dict)
    object_name: str | None = None

    @contextmanager
    def key(self, key: str) -> Iterator[None]:
        """Re-raise hrsm errors raised while building ``key`` as a ScenarioError naming it."""
        try:
            yield
        except ScenarioError:
            raise
        except HrsmError as error:
            raise ScenarioError(self.source, key, str(error)) from None

    def error(self, key: str, message: str) -> ScenarioError:
        """A ScenarioError on ``key`` of this file (to raise)."""
        return ScenarioError(self.source, key, message)

    def target(self, key: str, name: str) -> Cylinder:
        """The obstacle or object called ``name`` (``key`` names the file's entry)."""
        if name not in self.cylinders:
            raise self.error(key, f"no obstacle or object named {name!r}")
        return self.cylinders[name]
