"""Seeded synthetic surfaces with known heights, the truth for flatness measurements (thesis §1.1, §2).

A ``Surface`` is a sum of components, each a frozen dataclass with a vectorised
``height_mm(x_mm, y_mm)``. Everything is in mm except slopes (mm/m, as flatness is quoted, §1.4:
0.05 mm/m) and the twist coefficient (mm/m^2). ``to_dict``/``from_dict`` give plain JSON-able
dicts, so the service can report the truth next to a measurement.

Components: ``Plane`` (offset and tilt), ``Bow`` (parabolic or spherical sag), ``Twist`` (saddle
h = c x y), ``Bump`` (Gaussian), ``Disc`` (flat-topped, a shim), ``Waviness`` (a sinusoid along a
direction) and ``Flange`` (heights around an annulus). A flange is undefined off its ring: it returns
NaN there (or raises, ``outside="raise"``), and NaN propagates through the sum.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np


def _xy(x_mm, y_mm) -> tuple[np.ndarray, np.ndarray]:
    return np.broadcast_arrays(np.asarray(x_mm, dtype=float), np.asarray(y_mm, dtype=float))


@dataclass(frozen=True)
class Plane:
    """h = offset + slope_x * x + slope_y * y; ``slope_x_mm_per_m`` is dh/dx (tilt about y)."""

    slope_x_mm_per_m: float = 0.0
    slope_y_mm_per_m: float = 0.0
    offset_mm: float = 0.0

    def height_mm(self, x_mm, y_mm) -> np.ndarray:
        x, y = _xy(x_mm, y_mm)
        return self.offset_mm + (self.slope_x_mm_per_m * x + self.slope_y_mm_per_m * y) / 1000.0


@dataclass(frozen=True)
class Bow:
    """Rotationally symmetric sag: the centre is ``amplitude_mm`` above the circle of diameter span.

    ``profile="parabolic"``: h = A (1 - (2 r / span)^2). ``"spherical"``: the sphere through that
    centre and rim, h = sign(A) (sqrt(R^2 - r^2) - sqrt(R^2 - (span/2)^2)); NaN beyond r = R.
    """

    amplitude_mm: float
    span_mm: float
    centre_x_mm: float = 0.0
    centre_y_mm: float = 0.0
    profile: str = "parabolic"

    def __post_init__(self) -> None:
        if self.profile not in ("parabolic", "spherical") or not self.span_mm > 0:
            raise ValueError(f"Bow needs span_mm > 0 and a parabolic/spherical profile, got {self}")

    def height_mm(self, x_mm, y_mm) -> np.ndarray:
        x, y = _xy(x_mm, y_mm)
        r2 = (x - self.centre_x_mm) ** 2 + (y - self.centre_y_mm) ** 2
        half2 = (self.span_mm / 2) ** 2
        if self.profile == "parabolic" or self.amplitude_mm == 0:
            return self.amplitude_mm * (1.0 - r2 / half2)
        sag = abs(self.amplitude_mm)
        radius_mm = (half2 + sag**2) / (2 * sag)
        with np.errstate(invalid="ignore"):  # difference of square roots, without cancellation
            cap = (half2 - r2) / (np.sqrt(radius_mm**2 - r2) + math.sqrt(radius_mm**2 - half2))
        return math.copysign(1.0, self.amplitude_mm) * cap


@dataclass(frozen=True)
class Twist:
    """Saddle h = c (x - x0)(y - y0), c in mm/m^2 with x, y in m."""

    c_mm_per_m2: float
    centre_x_mm: float = 0.0
    centre_y_mm: float = 0.0

    def height_mm(self, x_mm, y_mm) -> np.ndarray:
        x, y = _xy(x_mm, y_mm)
        return self.c_mm_per_m2 * (x - self.centre_x_mm) * (y - self.centre_y_mm) / 1e6


@dataclass(frozen=True)
class Bump:
    """Gaussian bump h = A exp(-(r / radius)^2): peak A at the centre, A/e at r = radius."""

    amplitude_mm: float
    centre_x_mm: float
    centre_y_mm: float
    radius_mm: float

    def height_mm(self, x_mm, y_mm) -> np.ndarray:
        x, y = _xy(x_mm, y_mm)
        r2 = (x - self.centre_x_mm) ** 2 + (y - self.centre_y_mm) ** 2
        return self.amplitude_mm * np.exp(-r2 / self.radius_mm**2)


@dataclass(frozen=True)
class Disc:
    """A flat-topped disc: h = delta inside the circle of ``radius_mm`` (edge included), 0 outside; a
    shim or a chip under the surface, raised (or lowered, delta < 0) by a fixed amount."""

    delta_mm: float
    centre_x_mm: float
    centre_y_mm: float
    radius_mm: float

    def height_mm(self, x_mm, y_mm) -> np.ndarray:
        x, y = _xy(x_mm, y_mm)
        r2 = (x - self.centre_x_mm) ** 2 + (y - self.centre_y_mm) ** 2
        return np.where(r2 <= self.radius_mm**2, self.delta_mm, 0.0)


@dataclass(frozen=True)
class Waviness:
    """h = A sin(2 pi s / wavelength + phase), s the coordinate along ``direction_rad`` (0: x)."""

    amplitude_mm: float
    wavelength_mm: float
    direction_rad: float = 0.0
    phase_rad: float = 0.0

    def height_mm(self, x_mm, y_mm) -> np.ndarray:
        x, y = _xy(x_mm, y_mm)
        s = x * math.cos(self.direction_rad) + y * math.sin(self.direction_rad)
        return self.amplitude_mm * np.sin(2 * math.pi * s / self.wavelength_mm + self.phase_rad)


@dataclass(frozen=True)
class Flange:
    """Circular flange face: heights around an annulus inner_radius <= r <= outer_radius.

    h = offset + sum_n a_n cos(n psi - p_n) + plane tilt, psi the angle around the centre and
    ``harmonics`` a tuple of (n, a_n_mm, p_n_rad). Off the ring: NaN, or ValueError if
    ``outside="raise"``.
    """

    inner_radius_mm: float
    outer_radius_mm: float
    centre_x_mm: float = 0.0
    centre_y_mm: float = 0.0
    harmonics: tuple[tuple[int, float, float], ...] = ()
    slope_x_mm_per_m: float = 0.0
    slope_y_mm_per_m: float = 0.0
    offset_mm: float = 0.0
    outside: str = "nan"

    def __post_init__(self) -> None:
        if not 0 <= self.inner_radius_mm < self.outer_radius_mm or self.outside not in ("nan", "raise"):
            raise ValueError(f"Flange needs 0 <= inner < outer radius and outside 'nan'/'raise', got {self}")
        rows = tuple((int(n), float(a), float(p)) for n, a, p in self.harmonics)
        object.__setattr__(self, "harmonics", rows)

    def contains(self, x_mm, y_mm) -> np.ndarray:
        x, y = _xy(x_mm, y_mm)
        r = np.hypot(x - self.centre_x_mm, y - self.centre_y_mm)
        return (r >= self.inner_radius_mm) & (r <= self.outer_radius_mm)

    def height_mm(self, x_mm, y_mm) -> np.ndarray:
        x, y = _xy(x_mm, y_mm)
        inside = self.contains(x, y)
        if self.outside == "raise" and not inside.all():
            raise ValueError(f"{int((~inside).sum())} point(s) lie outside the flange annulus")
        dx, dy = x - self.centre_x_mm, y - self.centre_y_mm
        psi = np.arctan2(dy, dx)
        h = self.offset_mm + (self.slope_x_mm_per_m * dx + self.slope_y_mm_per_m * dy) / 1000.0
        for n, a_mm, p_rad in self.harmonics:
            h = h + a_mm * np.cos(n * psi - p_rad)
        return np.where(inside, h, np.nan)


_COMPONENTS = {cls.__name__.lower(): cls for cls in (Plane, Bow, Twist, Bump, Disc, Waviness, Flange)}
Component = Plane | Bow | Twist | Bump | Disc | Waviness | Flange


def _component_to_dict(component: Component) -> dict:
    d = asdict(component)
    if isinstance(component, Flange):
        d["harmonics"] = [list(row) for row in component.harmonics]
    return {"kind": type(component).__name__.lower(), **d}


def _component_from_dict(d: dict) -> Component:
    cls = _COMPONENTS.get(d.get("kind", ""))
    if cls is None:
        raise ValueError(f"unknown surface component kind {d.get('kind')!r}")
    names = {f.name for f in fields(cls)}
    unknown = set(d) - names - {"kind"}
    if unknown:
        raise ValueError(f"unknown fields for {cls.__name__}: {sorted(unknown)}")
    kwargs = {k: v for k, v in d.items() if k in names}
    if cls is Flange and "harmonics" in kwargs:
        kwargs["harmonics"] = tuple(tuple(row) for row in kwargs["harmonics"])
    return cls(**kwargs)


@dataclass(frozen=True)
class Surface:
    """Sum of components; heights in mm at (x_mm, y_mm), NaN where a component is undefined."""

    components: tuple[Component, ...] = ()

    def height_mm(self, x_mm, y_mm) -> np.ndarray:
        x, y = _xy(x_mm, y_mm)
        h = np.zeros(x.shape)
        for component in self.components:
            h = h + component.height_mm(x, y)
        return h

    def __add__(self, other: Surface | Component) -> Surface:
        extra = other.components if isinstance(other, Surface) else (other,)
        return Surface(self.components + tuple(extra))

    def to_dict(self) -> dict:
        return {"components": [_component_to_dict(c) for c in self.components]}

    @classmethod
    def from_dict(cls, d: dict) -> Surface:
        return cls(tuple(_component_from_dict(c) for c in d["components"]))


SURFACE_KINDS = ("plane", "bow", "twist", "bump", "waviness", "flange", "mixed")


def _random_component(rng: np.random.Generator, kind: str, size_mm: float, amplitude_mm: float) -> Component:
    half_mm = size_mm / 2
    signed = float(rng.uniform(-1.0, 1.0)) * amplitude_mm
    if kind == "plane":
        slopes = rng.uniform(-1.0, 1.0, 2) * amplitude_mm / (size_mm / 1000.0)
        return Plane(float(slopes[0]), float(slopes[1]), float(rng.uniform(-1.0, 1.0)) * amplitude_mm)
    if kind == "bow":
        return Bow(signed, size_mm, profile=str(rng.choice(["parabolic", "spherical"])))
    if kind == "twist":
        return Twist(signed / (half_mm / 1000.0) ** 2)
    if kind == "bump":
        cx, cy = (float(v) for v in rng.uniform(-0.6, 0.6, 2) * half_mm)
        return Bump(signed, cx, cy, float(rng.uniform(0.05, 0.2)) * size_mm)
    if kind == "waviness":
        return Waviness(float(rng.uniform(0.2, 1.0)) * amplitude_mm, float(rng.uniform(0.1, 0.5)) * size_mm,
                        float(rng.uniform(0, math.pi)), float(rng.uniform(0, 2 * math.pi)))
    if kind == "flange":
        harmonics = tuple((n, float(rng.uniform(0.1, 1.0)) * amplitude_mm / n, float(rng.uniform(0, 2 * math.pi)))
                          for n in (2, 3, 4))
        slopes = rng.uniform(-1.0, 1.0, 2) * amplitude_mm / (size_mm / 1000.0)
        return Flange(0.35 * size_mm, half_mm, harmonics=harmonics,
                      slope_x_mm_per_m=float(slopes[0]), slope_y_mm_per_m=float(slopes[1]))
    raise ValueError(f"unknown surface kind {kind!r}; expected one of {SURFACE_KINDS}")


def random_surface(seed: int, kind: str = "mixed", size_mm: float = 1000.0, amplitude_mm: float = 0.1) -> Surface:
    """Reproducible random surface over the square |x|, |y| <= size_mm / 2 (flange: outer diameter).

    ``amplitude_mm`` sets the height scale of each component (plane: rise across the size; bow, twist
    at the corners, bump: peak; waviness and flange harmonics: amplitude). ``"mixed"`` is a tilted
    plane plus bow, twist, a bump and waviness. Same seed, kind, size and amplitude: same surface.
    """
    rng = np.random.default_rng(seed)
    if kind == "mixed":
        parts = ("plane", "bow", "twist", "bump", "waviness")
        return Surface(tuple(_random_component(rng, k, size_mm, amplitude_mm) for k in parts))
    return Surface((_random_component(rng, kind, size_mm, amplitude_mm),))
