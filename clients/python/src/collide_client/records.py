"""Typed collision records, as the service's schema names them (``docs/records.md``).

A record is two bodies at the moment an N-body code reports their collision (or close
encounter), in the simulation's units. Plain dicts with the same keys are accepted
everywhere a :class:`Record` is; these classes only make the keys hard to misspell.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, Optional, Sequence, Tuple, Union

Vec3 = Tuple[float, float, float]


@dataclass
class Layer:
    """One layer of a body, from the centre outwards: a built-in material (``basalt``,
    ``ice``) and the fraction of the body's mass it holds."""

    material: str
    mass_fraction: float

    def to_json(self) -> Dict[str, Any]:
        return {"material": self.material, "mass_fraction": self.mass_fraction}


@dataclass
class Body:
    """One body: mass ``m``, radius ``r`` (the N-body code's, possibly inflated), position
    ``x`` and velocity ``v`` in the record's units, and optionally its physical radius (or
    bulk density in kg/m³), its water mass fraction or its layers, and a name."""

    m: float
    r: float
    x: Vec3
    v: Vec3
    name: Optional[str] = None
    r_physical: Optional[float] = None
    density: Optional[float] = None
    water_mass_fraction: Optional[float] = None
    layers: Optional[Sequence[Layer]] = None

    def to_json(self) -> Dict[str, Any]:
        out: Dict[str, Any] = {"m": self.m, "r": self.r, "x": list(self.x), "v": list(self.v)}
        if self.name is not None:
            out["name"] = self.name
        for key in ("r_physical", "density", "water_mass_fraction"):
            value = getattr(self, key)
            if value is not None:
                out[key] = value
        if self.layers is not None:
            out["layers"] = [layer.to_json() for layer in self.layers]
        return out


@dataclass
class Record:
    """A collision (``record_type="collision"``: the N-body code found the bodies
    overlapping) or a close encounter (``"encounter"``), at simulation time ``t``, in
    ``units`` (length, time, mass names as REBOUND's, e.g. ``("au", "yr2pi", "msun")``) with
    the simulation's gravitational constant ``G``."""

    bodies: Sequence[Body]
    t: Optional[float] = None
    units: Optional[Union[Dict[str, str], Sequence[str]]] = None
    G: Optional[float] = None
    record_type: str = "collision"
    id: Optional[str] = None
    extra: Dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> Dict[str, Any]:
        out: Dict[str, Any] = {"record_type": self.record_type,
                               "bodies": [b.to_json() if isinstance(b, Body) else dict(b) for b in self.bodies]}
        if self.id is not None:
            out["id"] = self.id
        if self.t is not None:
            out["t"] = self.t
        if self.units is not None:
            out["units"] = dict(self.units) if isinstance(self.units, dict) else list(self.units)
        if self.G is not None:
            out["G"] = self.G
        out.update(self.extra)
        return out

