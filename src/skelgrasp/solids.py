"""The solids of the synthetic scenes and their exact ray intersections.

Every primitive is a closed solid in its own frame ``(u, v, w)``: ``u`` along
``(cos yaw, sin yaw, 0)``, ``v`` along ``(-sin yaw, cos yaw, 0)``, ``w`` up (towards the
camera) from the base. A ray is intersected with a solid analytically, as the intersection
of the intervals of its parameter inside each slab, disc or quadric that bounds it
(:mod:`skelgrasp.synthetic` casts the rays and keeps the nearest hit).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from skelgrasp.steps.rectangles import fold_angle

TABLE_Z_M = 0.80
"""Depth of the table plane (metres): the paper's camera height."""


# --------------------------------------------------------------------------- ray algebra


def _slab(o: float, d: np.ndarray, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """The ray parameters where ``lo <= o + t d <= hi``, as (entry, exit) arrays."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (lo - o) / d
        t1 = (hi - o) / d
    parallel = d == 0
    inside = lo <= o <= hi
    near = np.where(parallel, -np.inf if inside else np.inf, np.minimum(t0, t1))
    far = np.where(parallel, np.inf if inside else -np.inf, np.maximum(t0, t1))
    return near, far


def _disc(p: float, q: float, dp: np.ndarray, dq: np.ndarray, r: float
          ) -> tuple[np.ndarray, np.ndarray]:
    """The ray parameters where ``(p + t dp)^2 + (q + t dq)^2 <= r^2``, as (entry, exit)."""
    a = dp * dp + dq * dq
    b = 2.0 * (p * dp + q * dq)
    c = p * p + q * q - r * r
    return _quadric(a, b, c)


def _quadric(a: np.ndarray, b: np.ndarray, c: float | np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
    """The interval where ``a t^2 + b t + c <= 0`` (``a >= 0``), as (entry, exit) arrays.

    Uses the cancellation-free form of the roots, so near-vertical rays stay exact.
    """
    c = np.broadcast_to(c, np.shape(a))
    disc = b * b - 4.0 * a * c
    root = np.sqrt(np.maximum(disc, 0.0))
    q = -0.5 * (b + np.copysign(root, b))
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = q / a, c / q
    near, far = np.fmin(t0, t1), np.fmax(t0, t1)
    empty = (disc < 0) | ~np.isfinite(near) | ~np.isfinite(far)
    near = np.where(empty, np.inf, near)
    far = np.where(empty, -np.inf, far)
    # A ray parallel to the axis (a = 0) is inside for all t or never; the linear term is
    # negligible over the metre a ray spans here.
    flat = a < 1e-18
    near = np.where(flat, np.where(c <= 0, -np.inf, np.inf), near)
    far = np.where(flat, np.where(c <= 0, np.inf, -np.inf), far)
    return near, far


def _first_hit(*intervals: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Entry depth into the intersection of the intervals, ``inf`` where it is empty."""
    near = np.maximum.reduce([i[0] for i in intervals])
    far = np.minimum.reduce([i[1] for i in intervals])
    return np.where((near <= far) & (near > 0), near, np.inf)


@dataclass(frozen=True)
class _Rays:
    """Rays of a block of pixels in a primitive's frame: origin ``o`` and directions ``d``."""

    o: tuple[float, float, float]
    du: np.ndarray
    dv: np.ndarray
    dw: np.ndarray


# --------------------------------------------------------------------------- primitives


@dataclass(frozen=True, kw_only=True)
class Primitive(ABC):
    """A solid on the table; subclasses add their sizes (metres)."""

    x: float
    y: float
    yaw: float = 0.0
    base: float = 0.0

    @property
    @abstractmethod
    def height(self) -> float:
        """Height of the solid itself, bottom to top (metres)."""

    @property
    @abstractmethod
    def reach(self) -> float:
        """Radius around ``(x, y)`` that holds the whole footprint (metres)."""

    def top_z(self, table_z: float = TABLE_Z_M) -> float:
        """Camera-frame z (depth) of the solid's highest point (metres)."""
        return table_z - self.base - self.height

    def local(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Table coordinates (camera x, y, metres) in the solid's ``(u, v)``."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = x - self.x, y - self.y
        return dx * c + dy * s, -dx * s + dy * c

    @abstractmethod
    def footprint(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether table points lie under the solid, as a pile's height map marks them.

        Parameters
        ----------
        x, y : (...) float array, metres
            The points' camera-frame x and y.

        Returns
        -------
        (...) bool array
            Of ``x``'s shape.
        """

    @abstractmethod
    def hit(self, rays: _Rays) -> np.ndarray:
        """Depth of each ray's first hit with the solid.

        Parameters
        ----------
        rays : _Rays
            The rays in the solid's frame (:meth:`rays`).

        Returns
        -------
        (...) float array, metres
            The ray parameter of the first hit (the depth for the default rays), of the
            directions' shape; ``inf`` for a miss.
        """

    def rays(self, dx: np.ndarray, dy: np.ndarray, table_z: float,
             origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
             dz: np.ndarray | float = 1.0) -> _Rays:
        """Rays ``origin + t (dx, dy, dz)`` (scene frame) in the solid's frame, for :meth:`hit`.

        The default is the top-down camera's ray through a pixel, whose parameter ``t`` is
        its depth.

        Parameters
        ----------
        dx, dy : (...) float array
            The directions' scene-frame x and y, per metre of ``dz``.
        table_z : float, metres
            The table plane's depth, the solid's base ``base`` above it.
        origin : (3,) float tuple, metres
            The rays' common origin in the scene frame (the camera's centre).
        dz : float or (...) float array
            The directions' scene-frame z, of ``dx``'s shape where an array.

        Returns
        -------
        _Rays
            The origin (metres) and directions in ``(u, v, w)``, ``w`` up from the base.
        """
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        base_z = table_z - self.base
        ox, oy = origin[0] - self.x, origin[1] - self.y
        o = (ox * c + oy * s, -ox * s + oy * c, base_z - origin[2])
        return _Rays(o=o, du=dx * c + dy * s, dv=-dx * s + dy * c,
                     dw=-np.broadcast_to(np.asarray(dz, dtype=float), np.shape(dx)))


@dataclass(frozen=True, kw_only=True)
class Box(Primitive):
    """A box ``lx`` along ``u``, ``ly`` along ``v``, ``h`` high (metres)."""

    lx: float
    ly: float
    h: float

    @property
    def height(self) -> float:
        return self.h

    @property
    def reach(self) -> float:
        return math.hypot(self.lx, self.ly) / 2

    @property
    def short_axis_rad(self) -> float:
        """Image angle of the box's shorter side: the closing direction across it."""
        return float(fold_angle(self.yaw if self.lx <= self.ly else self.yaw + math.pi / 2))

    def footprint(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether table points lie under the box (:meth:`Primitive.footprint`).

        Returns
        -------
        (...) bool array
            Of ``x``'s shape.
        """
        u, v = self.local(x, y)
        return (np.abs(u) <= self.lx / 2) & (np.abs(v) <= self.ly / 2)

    def hit(self, rays: _Rays) -> np.ndarray:
        """Each ray's first hit with the box's faces (:meth:`Primitive.hit`).

        Returns
        -------
        (...) float array, metres
            The hit's ray parameter, ``inf`` for a miss.
        """
        return _box_hit(rays, (-self.lx / 2, self.lx / 2), (-self.ly / 2, self.ly / 2), self.h)


def _box_hit(rays: _Rays, u: tuple[float, float], v: tuple[float, float], h: float
             ) -> np.ndarray:
    return _first_hit(_slab(rays.o[0], rays.du, *u), _slab(rays.o[1], rays.dv, *v),
                      _slab(rays.o[2], rays.dw, 0.0, h))


@dataclass(frozen=True, kw_only=True)
class Cylinder(Primitive):
    """A cylinder of ``radius``; upright ``h`` high, or lying with its axis along ``u`` and
    ``h`` long (then ``2 radius`` high)."""

    radius: float
    h: float
    upright: bool = True

    @property
    def height(self) -> float:
        return self.h if self.upright else 2 * self.radius

    @property
    def reach(self) -> float:
        return self.radius if self.upright else math.hypot(self.h / 2, self.radius)

    def footprint(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether table points lie under the cylinder: a disc upright, a rectangle lying.

        Returns
        -------
        (...) bool array
            Of ``x``'s shape.
        """
        u, v = self.local(x, y)
        if self.upright:
            return u * u + v * v <= self.radius**2
        return (np.abs(u) <= self.h / 2) & (np.abs(v) <= self.radius)

    def hit(self, rays: _Rays) -> np.ndarray:
        """Each ray's first hit with the cylinder's mantle or ends (:meth:`Primitive.hit`).

        Returns
        -------
        (...) float array, metres
            The hit's ray parameter, ``inf`` for a miss.
        """
        (ou, ov, ow), r = rays.o, self.radius
        if self.upright:
            return _first_hit(_disc(ou, ov, rays.du, rays.dv, r),
                              _slab(ow, rays.dw, 0.0, self.h))
        return _first_hit(_slab(ou, rays.du, -self.h / 2, self.h / 2),
                          _disc(ov, ow - r, rays.dv, rays.dw, r))


@dataclass(frozen=True, kw_only=True)
class Sphere(Primitive):
    """A ball of ``radius`` resting with its lowest point at ``base``."""

    radius: float

    @property
    def height(self) -> float:
        return 2 * self.radius

    @property
    def reach(self) -> float:
        return self.radius

    def centre(self, table_z: float = TABLE_Z_M) -> tuple[float, float, float]:
        """Camera-frame centre of the ball (metres)."""
        return (self.x, self.y, table_z - self.base - self.radius)

    def footprint(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether table points lie under the ball, in its widest disc.

        Returns
        -------
        (...) bool array
            Of ``x``'s shape.
        """
        u, v = self.local(x, y)
        return u * u + v * v <= self.radius**2

    def hit(self, rays: _Rays) -> np.ndarray:
        """Each ray's first hit with the ball's surface (:meth:`Primitive.hit`).

        Returns
        -------
        (...) float array, metres
            The hit's ray parameter, ``inf`` for a miss.
        """
        (ou, ov, ow), r = rays.o, self.radius
        a = rays.du**2 + rays.dv**2 + rays.dw**2
        b = 2.0 * (ou * rays.du + ov * rays.dv + (ow - r) * rays.dw)
        return _first_hit(_quadric(a, b, ou * ou + ov * ov + (ow - r) ** 2 - r * r))


@dataclass(frozen=True, kw_only=True)
class LShape(Primitive):
    """An L-shaped prism ``h`` high: two arms ``arm_width`` wide, ``lx`` along ``u`` and
    ``ly`` along ``v``, joined at the corner ``(-lx/2, -ly/2)`` of their bounding box, whose
    centre is ``(x, y)``. The centroid of its footprint lies off the solid when the arms are
    thin."""

    lx: float
    ly: float
    arm_width: float
    h: float

    @property
    def height(self) -> float:
        return self.h

    @property
    def reach(self) -> float:
        return math.hypot(self.lx, self.ly) / 2

    def _arms(self) -> tuple[tuple[tuple[float, float], tuple[float, float]], ...]:
        u0, v0 = -self.lx / 2, -self.ly / 2
        return (((u0, -u0), (v0, v0 + self.arm_width)),
                ((u0, u0 + self.arm_width), (v0, -v0)))

    def footprint(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether table points lie under either arm (:meth:`Primitive.footprint`).

        Returns
        -------
        (...) bool array
            Of ``x``'s shape.
        """
        u, v = self.local(x, y)
        inside = np.zeros(np.shape(u), dtype=bool)
        for (u0, u1), (v0, v1) in self._arms():
            inside |= (u >= u0) & (u <= u1) & (v >= v0) & (v <= v1)
        return inside

    def hit(self, rays: _Rays) -> np.ndarray:
        """Each ray's first hit with the nearer of the two arms' boxes.

        Returns
        -------
        (...) float array, metres
            The hit's ray parameter, ``inf`` for a miss.
        """
        return np.minimum.reduce([_box_hit(rays, us, vs, self.h) for us, vs in self._arms()])


@dataclass(frozen=True, kw_only=True)
class Ring(Primitive):
    """A hollow upright cylinder (a ring, a mug without handle) ``h`` high with radii
    ``outer`` > ``inner``, open at both ends: the table shows through the hole, where the
    centroid of its footprint lies."""

    outer: float
    inner: float
    h: float

    @property
    def height(self) -> float:
        return self.h

    @property
    def reach(self) -> float:
        return self.outer

    def footprint(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether table points lie under the ring's wall, not in its hole.

        Returns
        -------
        (...) bool array
            Of ``x``'s shape.
        """
        u, v = self.local(x, y)
        rr = u * u + v * v
        return (rr <= self.outer**2) & (rr >= self.inner**2)

    def hit(self, rays: _Rays) -> np.ndarray:
        """Each ray's first hit with the ring's walls or rims (:meth:`Primitive.hit`).

        Returns
        -------
        (...) float array, metres
            The hit's ray parameter, ``inf`` for a miss.
        """
        ou, ov, ow = rays.o
        w0, w1 = _slab(ow, rays.dw, 0.0, self.h)
        o0, o1 = _disc(ou, ov, rays.du, rays.dv, self.outer)
        i0, i1 = _disc(ou, ov, rays.du, rays.dv, self.inner)
        near, far = np.maximum(w0, o0), np.minimum(w1, o1)
        # Entering the outer cylinder inside the hole, the ray meets the inner wall where it
        # leaves the hole, if that is still within the solid's height.
        in_hole = (i0 < near) & (near < i1)
        near = np.where(in_hole, i1, near)
        return np.where((near <= far) & (near > 0), near, np.inf)
