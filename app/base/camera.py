"""Orbit camera for a Z-up world (pure numpy, no GL).

Conventions
-----------
* World: right-handed, **Z up**, metres.
* The camera orbits ``target`` at ``distance``; ``azimuth`` (radians) is measured in the x-y
  plane from +x towards +y, ``elevation`` (radians) from the x-y plane towards +z. The eye is::

      eye = target + distance * (cos(el) cos(az), cos(el) sin(az), sin(el))

  e.g. ``azimuth = -pi/2, elevation = 0`` puts the eye on the -y side looking along +y, which
  shows the x-z plane with x to the right and z up (see :meth:`OrbitCamera.planar_xz`).
* Matrices are OpenGL-style (right-handed eye space looking down -z, clip z in [-w, w]),
  returned as **row-major float32 numpy (4, 4)** arrays that act on column vectors:
  ``p_clip = P @ V @ [x, y, z, 1]``. GLSL ``mat4`` uniforms are column-major, so upload the
  transpose: ``prog["u_view"].write(V.T.copy().tobytes())`` (or ``np.ascontiguousarray(V.T)``).
  ImGuizmo's ``Matrix16`` is column-major too: ``Matrix16(V.T.flatten())``.
* Pixels: framebuffer pixels with the origin at the **top-left** corner, y down; pixel ``(i, j)``
  covers ``[i, i+1) x [j, j+1)`` so its centre is ``(i + 0.5, j + 0.5)``.

The camera is an immutable value (a frozen dataclass): :meth:`orbit`, :meth:`pan`, :meth:`zoom`,
:meth:`reset` and :meth:`fit` return a *new* camera, so app state can hold it as plain data and
an update step can replace it (``cam = cam.orbit(dx, dy)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

ORBIT_RAD_PER_PX = 0.008
"""Orbit speed: radians of azimuth/elevation per pixel of mouse drag."""

ZOOM_PER_STEP = 1.15
"""Zoom factor per wheel notch (distance or ortho half-height divides by this)."""

MAX_ELEVATION = math.radians(89.5)
"""Elevation is clamped to +-this to keep the Z-up basis well defined."""

MIN_DISTANCE = 1e-3
MAX_DISTANCE = 1e5


def _as_vec3(v: ArrayLike, name: str) -> NDArray[np.float64]:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.shape != (3,):
        raise ValueError(f"{name} must have 3 components, got shape {np.shape(v)}")
    return a


@dataclass(frozen=True)
class OrbitCamera:
    """An orbit camera (see the module docstring for conventions).

    Attributes:
        target: point the camera looks at and orbits around, world metres.
        distance: eye-to-target distance, metres (> 0). In orthographic mode it only places
            the eye (and hence the picking-ray origins); the image scale is ``ortho_half_height``.
        azimuth: radians, from +x towards +y.
        elevation: radians, clamped to +-89.5 degrees.
        fov_y: vertical field of view in degrees (perspective mode).
        orthographic: use an orthographic projection.
        ortho_half_height: half the visible height in metres (orthographic mode).
        home: the parameters :meth:`reset` returns to (defaults to the constructor values).
    """

    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    distance: float = 3.0
    azimuth: float = math.radians(-60.0)
    elevation: float = math.radians(25.0)
    fov_y: float = 45.0
    orthographic: bool = False
    ortho_half_height: float = 1.0
    home: tuple | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = tuple(float(c) for c in _as_vec3(self.target, "target"))
        object.__setattr__(self, "target", t)
        object.__setattr__(self, "distance", float(np.clip(self.distance, MIN_DISTANCE, MAX_DISTANCE)))
        object.__setattr__(self, "elevation", float(np.clip(self.elevation, -MAX_ELEVATION, MAX_ELEVATION)))
        object.__setattr__(self, "azimuth", float(self.azimuth))
        if not 1.0 <= self.fov_y <= 170.0:
            raise ValueError(f"fov_y must be in [1, 170] degrees, got {self.fov_y}")
        object.__setattr__(self, "ortho_half_height", float(max(self.ortho_half_height, 1e-6)))
        if self.home is None:
            object.__setattr__(self, "home", self._params())

    # ------------------------------------------------------------------ constructors
    @classmethod
    def planar_xz(
        cls, target: ArrayLike = (0.0, 0.0, 0.0), half_height: float = 1.0, distance: float = 5.0
    ) -> OrbitCamera:
        """Orthographic view of the x-z plane for planar models: eye on the -y side looking
        along +y, x to the right, z up."""
        t = tuple(float(c) for c in _as_vec3(target, "target"))
        return cls(
            target=t,
            distance=distance,
            azimuth=-math.pi / 2,
            elevation=0.0,
            orthographic=True,
            ortho_half_height=half_height,
        )

    def _params(self) -> tuple:
        return (
            self.target,
            self.distance,
            self.azimuth,
            self.elevation,
            self.fov_y,
            self.orthographic,
            self.ortho_half_height,
        )

    # ------------------------------------------------------------------ geometry
    @property
    def eye(self) -> NDArray[np.float64]:
        """Eye position, world metres, shape (3,)."""
        ce = math.cos(self.elevation)
        d = np.array([ce * math.cos(self.azimuth), ce * math.sin(self.azimuth), math.sin(self.elevation)])
        return np.asarray(self.target) + self.distance * d

    def basis(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(right, up, forward)`` unit vectors of the camera in world coordinates."""
        ce, se = math.cos(self.elevation), math.sin(self.elevation)
        ca, sa = math.cos(self.azimuth), math.sin(self.azimuth)
        forward = -np.array([ce * ca, ce * sa, se])
        right = np.array([-sa, ca, 0.0])  # = normalize(forward x z), well defined for |el| < 90
        up = np.cross(right, forward)
        return right, up, forward

    def clip_planes(self) -> tuple[float, float]:
        """``(near, far)`` distances along the view direction, metres.

        Perspective: ``(0.01 d, 100 d)``. Orthographic: a symmetric slab ``(-R, R)`` around the
        eye with ``R = 100 max(d, half_height)`` (objects behind the eye stay visible).
        """
        if self.orthographic:
            r = 100.0 * max(self.distance, self.ortho_half_height)
            return -r, r
        return max(self.distance * 0.01, 1e-4), self.distance * 100.0

    def view_matrix(self) -> NDArray[np.float32]:
        """World -> eye transform, row-major float32 (4, 4) (upload the transpose to GLSL)."""
        right, up, forward = self.basis()
        eye = self.eye
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = right, up, -forward
        m[:3, 3] = -m[:3, :3] @ eye
        return m.astype(np.float32)

    def projection_matrix(self, aspect: float) -> NDArray[np.float32]:
        """Eye -> clip transform (OpenGL, z in [-w, w]), row-major float32 (4, 4).

        Args:
            aspect: viewport width / height.
        """
        if aspect <= 0:
            raise ValueError(f"aspect must be > 0 (width / height), got {aspect}")
        near, far = self.clip_planes()
        m = np.zeros((4, 4))
        if self.orthographic:
            hh = self.ortho_half_height
            hw = hh * aspect
            m[0, 0], m[1, 1] = 1.0 / hw, 1.0 / hh
            m[2, 2] = -2.0 / (far - near)
            m[2, 3] = -(far + near) / (far - near)
            m[3, 3] = 1.0
        else:
            f = 1.0 / math.tan(math.radians(self.fov_y) / 2)
            m[0, 0], m[1, 1] = f / aspect, f
            m[2, 2] = (far + near) / (near - far)
            m[2, 3] = 2.0 * far * near / (near - far)
            m[3, 2] = -1.0
        return m.astype(np.float32)

    def world_per_pixel(self, viewport_h: int) -> float:
        """Metres per pixel at the target depth for a viewport ``viewport_h`` pixels high."""
        if self.orthographic:
            return 2.0 * self.ortho_half_height / viewport_h
        return 2.0 * self.distance * math.tan(math.radians(self.fov_y) / 2) / viewport_h

    # ------------------------------------------------------------------ interaction
    def orbit(self, dx_px: float, dy_px: float) -> OrbitCamera:
        """Rotate around the target by a mouse drag of ``(dx, dy)`` pixels ("grab the world":
        dragging right turns the scene right, dragging down tilts it towards the viewer).
        Distance and target are unchanged."""
        return replace(
            self,
            azimuth=self.azimuth - dx_px * ORBIT_RAD_PER_PX,
            elevation=self.elevation + dy_px * ORBIT_RAD_PER_PX,
        )

    def pan(self, dx_px: float, dy_px: float, viewport_h: int) -> OrbitCamera:
        """Translate target and eye in the view plane so that a point at the target depth
        follows the cursor by ``(dx, dy)`` pixels."""
        right, up, _ = self.basis()
        s = self.world_per_pixel(viewport_h)
        t = np.asarray(self.target) - right * dx_px * s + up * dy_px * s
        return replace(self, target=tuple(float(c) for c in t))

    def zoom(self, wheel_steps: float) -> OrbitCamera:
        """Zoom in for ``wheel_steps > 0`` (distance, and ortho half-height, divide by
        :data:`ZOOM_PER_STEP` per step)."""
        k = ZOOM_PER_STEP ** (-wheel_steps)
        return replace(self, distance=self.distance * k, ortho_half_height=self.ortho_half_height * k)

    def reset(self) -> OrbitCamera:
        """The camera's home view (the constructor values, or the last :meth:`fit`/``set_home``)."""
        t, d, az, el, fov, ortho, hh = self.home  # type: ignore[misc]
        return replace(
            self,
            target=t,
            distance=d,
            azimuth=az,
            elevation=el,
            fov_y=fov,
            orthographic=ortho,
            ortho_half_height=hh,
        )

    def set_home(self) -> OrbitCamera:
        """A copy whose home view (for :meth:`reset`) is the current view."""
        return replace(self, home=self._params())

    def with_projection(self, orthographic: bool) -> OrbitCamera:
        """Switch projection, keeping the apparent size at the target depth."""
        if orthographic == self.orthographic:
            return self
        half = self.distance * math.tan(math.radians(self.fov_y) / 2)
        if orthographic:
            return replace(self, orthographic=True, ortho_half_height=half)
        d = self.ortho_half_height / math.tan(math.radians(self.fov_y) / 2)
        return replace(self, orthographic=False, distance=d)

    def fit(
        self,
        points: ArrayLike,
        size: tuple[int, int],
        rect: tuple[float, float, float, float] | None = None,
        margin_px: float = 0.0,
    ) -> OrbitCamera:
        """Frame ``points`` inside the pixel rectangle ``rect`` of a ``size`` framebuffer.

        The view direction and projection are kept; the target and the distance (perspective)
        or half-height (orthographic) are chosen so that every point projects inside ``rect``
        shrunk by ``margin_px`` on each side. The rest of the framebuffer (what docked panels
        cover) may show more of the scene, but nothing that has to be seen is there.

        Orthographic, exactly: with ``a = p·right`` and ``b = p·up``, the metres per pixel are
        ``s = max(span(a) / w, span(b) / h)`` of the inner rectangle's ``w, h``, and the target
        is placed so that the middle of the spans lands on the rectangle's centre. Perspective:
        the bounding sphere (centre c, radius r) of the points is put at the distance
        ``d = r √(1 + m²) / m`` where ``m = tan(fov/2) · min(w, h) / H`` is the half-extent of
        the rectangle in tangent units, with c on the rectangle's centre ray (every point is then
        inside, roughly: a sphere off the axis projects a little larger); then ``d`` is scaled
        by how much of the rectangle the points' projected box fills, and the box re-centred,
        until the points just fill the rectangle.

        Args:
            points: (N, 3) world metres (N >= 1).
            size: framebuffer ``(W, H)`` in pixels.
            rect: ``(x, y, w, h)`` pixels, top-left origin (``None`` = the whole framebuffer).
            margin_px: free pixels kept inside ``rect`` on every side.

        Returns:
            A camera whose home view (:meth:`reset`) is the framed view.
        """
        P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if not len(P) or not np.all(np.isfinite(P)):
            raise ValueError("fit needs one or more finite points")
        W, H = int(size[0]), int(size[1])
        x0, y0, rw, rh = rect if rect is not None else (0.0, 0.0, float(W), float(H))
        m = min(float(margin_px), 0.25 * rw, 0.25 * rh)
        x0, y0, rw, rh = x0 + m, y0 + m, max(rw - 2 * m, 1.0), max(rh - 2 * m, 1.0)
        cx, cy = x0 + rw / 2, y0 + rh / 2  # where the points' middle goes (pixels)
        right, up, forward = self.basis()
        a, b, f = P @ right, P @ up, P @ forward
        centre = (
            right * (a.max() + a.min()) / 2 + up * (b.max() + b.min()) / 2 + forward * (f.max() + f.min()) / 2
        )
        radius = max(float(np.max(np.linalg.norm(P - centre, axis=1))), 1e-3)

        shift = np.zeros(2)  # pixels: where the centre lands, relative to the rectangle's centre

        def placed(d: float, s: float) -> OrbitCamera:
            # s = metres per pixel at the centre's depth: shift the target so that the
            # centre lands on (cx, cy) + shift instead of the framebuffer's middle
            t = centre - right * (cx + shift[0] - W / 2) * s + up * (cy + shift[1] - H / 2) * s
            return replace(self, target=tuple(float(c) for c in t), distance=d, ortho_half_height=s * H / 2)

        if self.orthographic:
            s = max(float(np.ptp(a)) / rw, float(np.ptp(b)) / rh, 2e-3 / min(rw, rh))
            return placed(max(self.distance, 3 * radius), s).set_home()
        tan_half = math.tan(math.radians(self.fov_y) / 2)
        m_tan = tan_half * min(rw, rh) / H
        d = radius * math.sqrt(1 + m_tan * m_tan) / m_tan  # the bounding sphere fits: an upper bound

        def measure(d: float) -> tuple[OrbitCamera, float, float, NDArray[np.float64]]:
            # the camera at distance d; the fraction of the rectangle the points' projected box
            # fills (1 = just fits), the worst point's distance from the rectangle's centre in
            # half-sizes (<= 1: everything inside), and the box's middle (pixels)
            cam = placed(d, 2 * d * tan_half / H)
            px, depth = cam.project(P, W, H)
            if np.any(depth <= 0.05 * d):  # a point at (or behind) the eye: move back
                return cam, math.inf, math.inf, np.array([cx, cy])
            lo, hi = px.min(axis=0), px.max(axis=0)
            fill = max((hi[0] - lo[0]) / rw, (hi[1] - lo[1]) / rh)
            worst = max(max(cx - lo[0], hi[0] - cx) / (rw / 2), max(cy - lo[1], hi[1] - cy) / (rh / 2))
            return cam, fill, worst, (lo + hi) / 2

        # the projected size goes roughly as 1/d and the box's middle moves with the shift:
        # damped steps d <- d * fill^0.7, shift <- shift - 0.6 (middle - centre) converge in a
        # handful of rounds (undamped ones oscillate when the points span a range of depths)
        cam, fill, worst, mid = measure(d)
        for _ in range(24):
            if abs(fill - 1.0) < 1e-3 and worst <= 1.0 + 1e-6:
                break
            if math.isfinite(fill):  # damped: near points move more than the centre does
                shift -= 0.6 * (mid - (cx, cy))
                d *= fill**0.7
            else:
                d *= 2.0
            cam, fill, worst, mid = measure(d)
        for _ in range(8):  # make sure: nothing outside
            if worst <= 1.0 + 1e-6:
                break
            d *= 2.0 if not math.isfinite(worst) else worst * 1.001
            cam, fill, worst, mid = measure(d)
        return cam.set_home()

    # ------------------------------------------------------------------ picking
    def screen_ray(
        self, x_px: float, y_px: float, w: int, h: int
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World-space ray through the framebuffer point ``(x_px, y_px)`` (top-left origin).

        Returns:
            ``(origin, direction)``, each shape (3,); ``direction`` is unit length. Perspective:
            the origin is the eye. Orthographic: the origin is on the near plane and the
            direction is the view direction.
        """
        right, up, forward = self.basis()
        nx = 2.0 * x_px / w - 1.0
        ny = 1.0 - 2.0 * y_px / h
        aspect = w / h
        if self.orthographic:
            hh = self.ortho_half_height
            near, _ = self.clip_planes()
            origin = self.eye + right * nx * hh * aspect + up * ny * hh + forward * near
            return origin, forward.copy()
        t = math.tan(math.radians(self.fov_y) / 2)
        d = forward + right * nx * t * aspect + up * ny * t
        return self.eye, d / np.linalg.norm(d)

    def project(
        self, points_world: ArrayLike, w: int, h: int
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Project world points to framebuffer pixels.

        Args:
            points_world: (N, 3) or (3,) metres.
            w, h: framebuffer size in pixels.

        Returns:
            ``(pixels, depth)``: pixels (N, 2) float, top-left origin (``floor`` gives the pixel
            index); depth (N,) metres in front of the eye along the view direction (<= 0 means
            behind the eye, where the pixel values are meaningless).
        """
        p = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        v = self.view_matrix().astype(np.float64)
        pr = self.projection_matrix(w / h).astype(np.float64)
        ph = np.concatenate([p, np.ones((len(p), 1))], axis=1)
        eye_space = ph @ v.T
        clip = eye_space @ pr.T
        wc = clip[:, 3:4]
        wc = np.where(np.abs(wc) < 1e-12, 1e-12, wc)
        ndc = clip[:, :2] / wc
        px = np.stack([(ndc[:, 0] + 1.0) * 0.5 * w, (1.0 - ndc[:, 1]) * 0.5 * h], axis=1)
        return px, -eye_space[:, 2]


def ray_plane_intersection(
    origin: ArrayLike, direction: ArrayLike, plane_point: ArrayLike, plane_normal: ArrayLike
) -> NDArray[np.float64] | None:
    """Point where the ray ``origin + t direction`` (t >= 0) meets the plane through
    ``plane_point`` with normal ``plane_normal``; ``None`` if parallel or behind the origin."""
    o = _as_vec3(origin, "origin")
    d = _as_vec3(direction, "direction")
    p0 = _as_vec3(plane_point, "plane_point")
    n = _as_vec3(plane_normal, "plane_normal")
    denom = float(d @ n)
    if abs(denom) < 1e-12:
        return None
    t = float((p0 - o) @ n) / denom
    if t < 0:
        return None
    return o + t * d


# =====================================================================================================
# named views (ikplay render --view, a lesson step's "view")
# =====================================================================================================

VIEWS: dict[str, str] = {
    "home": "the scene's own camera",
    "front": "looking along +y (x right, z up), perspective",
    "side": "from +x looking along -x (y right, z up), perspective",
    "top": "looking straight down (x right, y up), perspective",
    "iso": "45 degrees around, 30 degrees up, perspective",
    "2d": "orthographic front view (the x-z plane)",
}


def view_camera(cam: OrbitCamera, name: str) -> OrbitCamera:
    """The camera for a named view (see :data:`VIEWS`), keeping ``cam``'s target and distance.

    Raises ValueError listing the valid names. The result is its own home (Reset view keeps it).
    """
    if name not in VIEWS:
        raise ValueError(f"unknown view {name!r}; valid views: {', '.join(VIEWS)}")
    if name == "home":
        return cam
    half = cam.ortho_half_height if cam.orthographic else cam.distance * math.tan(math.radians(cam.fov_y) / 2)
    angles = {
        "front": (-90.0, 0.0),
        "side": (0.0, 0.0),
        "top": (-90.0, 89.5),
        "iso": (-45.0, 30.0),
        "2d": (-90.0, 0.0),
    }[name]
    out = replace(
        cam,
        azimuth=math.radians(angles[0]),
        elevation=math.radians(angles[1]),
        orthographic=name == "2d" or (cam.orthographic and name != "iso"),
        ortho_half_height=half,
        home=None,
    )
    return out
