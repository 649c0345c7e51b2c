"""Software-rendered frames of the vehicle: the ``rgb_array`` and ``human`` render modes.

:class:`Renderer` keeps the last ``trail`` poses of one vehicle and draws, with Pillow
(a dependency of matplotlib) into a ``(H, W, 3) uint8`` array:

* the hull: the exact silhouette of the body ellipsoid (:data:`auv_gym.rerun_log.
  BODY_HALF_SIZES`, the hull the Rerun recordings show) under the camera projection, and the
  body axes (x forward red, y starboard green, z down blue) from the body→NED quaternion;
* the velocity arrow (body-frame linear velocity ``x1..x3`` turned into NED) and a thinner
  arrow for the applied force (``tau[:3]``, same rotation);
* the position trail, a grid in the horizontal plane through the vehicle (it slides past as
  the vehicle moves), a north/east/down compass and a scale bar;
* text: time, ``|v|`` and ``|ω|``.

Camera: orthographic, centred on the current position, looking along the NED direction
``f = (cos el cos az, cos el sin az, sin el)`` (``az`` from north towards east, ``el``
downwards); screen right is ``r = (-sin az, cos az, 0)`` and screen up ``u = r × f``, so a
point ``p`` lands at pixel ``(cx + s r·(p - c), cy - s u·(p - c))`` with ``s`` pixels per
metre. ``elevation_deg=90, azimuth_deg=0`` is a map view (north up, east right). The scale
zooms out (down to an eighth) so that the trail fits the frame.

A 320×240 frame takes a few milliseconds (``scripts/bench_render.py`` prints it beside the
env step and the video encoding of the same frames; figures in the README): about half of
what encoding it into an MP4 costs, so a recorded step is not dominated by the drawing.

``human`` mode shows the frames in a matplotlib window; it needs a display (``DISPLAY`` or
``WAYLAND_DISPLAY`` on Linux) and an interactive matplotlib backend, and says so otherwise.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

#: Colours (RGB) of what is drawn; the axes and arrows match the Rerun recordings.
COLORS = {
    "background": (16, 30, 46),
    "grid": (38, 58, 80),
    "trail": (90, 200, 250),
    "hull": (235, 200, 40),
    "hull_edge": (150, 120, 20),
    "x": (230, 60, 60),
    "y": (60, 200, 60),
    "z": (60, 100, 240),
    "velocity": (250, 120, 30),
    "force": (255, 90, 170),
    "text": (235, 235, 235),
}
RENDER_MODES = ("rgb_array", "human")


def has_display() -> bool:
    """Whether a window can open here (macOS and Windows: always; else DISPLAY/WAYLAND)."""
    if sys.platform == "darwin" or sys.platform.startswith("win"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def rotation_matrix_wxyz(q: npt.ArrayLike) -> Array:
    """Rotation matrix body→NED of the unit quaternion ``(w, x, y, z)`` (normalized here)."""
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _vector(name: str, value: Any, n: int) -> Array:
    a = np.asarray(value, dtype=np.float64).reshape(-1)
    if a.shape != (n,):
        raise ValueError(f"{name}: expected {n} numbers, got shape {np.shape(value)}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: values must be finite, got {a}")
    return a


def _size(name: str, value: Any, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not lo <= value <= hi:
        raise ValueError(f"{name}: must be an integer in {lo}..{hi}, got {value!r}")
    return int(value)


class Renderer:
    """Frames of one vehicle for ``render_mode="rgb_array"`` / ``"human"``.

    Call :meth:`reset` at an episode's start, :meth:`add` once per control step (and once
    after the reset), then :meth:`frame` for an image or :meth:`show` to put it on screen.

    Args:
        width, height: Frame size in pixels (16..4096).
        trail: Poses kept for the trail (>= 2).
        mode: ``"rgb_array"`` (frames only) or ``"human"`` (also :meth:`show`; needs a display:
            ``RuntimeError`` here without one).
        pixels_per_metre: Scale before zooming out for the trail (default ``min(W, H) / 8``).
        azimuth_deg, elevation_deg: Camera direction (see the module docstring).
        velocity_scale: Arrow length in metres per m/s (the Rerun recordings use 2).
        force_scale: Force arrow length in metres per newton.
        fps: Frames per second of :meth:`show` (the env's ``metadata["render_fps"]``).

    Raises:
        ValueError: A size, scale or mode out of range (naming it).
        RuntimeError: ``mode="human"`` without a display.
    """

    def __init__(self, width: int = 320, height: int = 240, trail: int = 200, *,
                 mode: str = "rgb_array", pixels_per_metre: float | None = None,
                 azimuth_deg: float = -35.0, elevation_deg: float = 30.0,
                 velocity_scale: float = 2.0, force_scale: float = 0.05,
                 fps: float = 10.0) -> None:
        from auv_gym.rerun_log import BODY_HALF_SIZES

        self.width = _size("width", width, 16, 4096)
        self.height = _size("height", height, 16, 4096)
        self.trail = _size("trail", trail, 2, 10**6)
        if mode not in RENDER_MODES:
            raise ValueError(f"mode: expected one of {RENDER_MODES}, got {mode!r}")
        self.mode = mode
        s0 = min(self.width, self.height) / 8.0 if pixels_per_metre is None else pixels_per_metre
        for name, v in (("pixels_per_metre", s0), ("velocity_scale", velocity_scale),
                        ("force_scale", force_scale), ("fps", fps)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be > 0, got {v}")
        if not (np.isfinite(azimuth_deg) and np.isfinite(elevation_deg)
                and -90.0 <= elevation_deg <= 90.0):
            raise ValueError(f"elevation_deg: must be in -90..90, got {elevation_deg}")
        self.pixels_per_metre = float(s0)
        self.velocity_scale = float(velocity_scale)
        self.force_scale = float(force_scale)
        self.fps = float(fps)
        az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
        f = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        r = np.array([-np.sin(az), np.cos(az), 0.0])
        #: (2, 3) projection: rows are screen right and screen up, in NED.
        self.projection = np.stack([r, np.cross(r, f)])
        self.half_sizes = np.asarray(BODY_HALF_SIZES, dtype=np.float64)
        #: Length of the drawn body x axis (its tip is the red pixel farthest from the centre).
        self.axis_length = 1.5 * float(self.half_sizes[0])
        self._trail_buf = np.empty((self.trail, 3))  # ring buffer of positions
        self._n = 0  # positions added since the reset
        self._last: dict[str, Any] | None = None
        self._font: Any = None
        self._glyphs: dict[str, Any] = {}
        self._advance = 0.0
        self._bg: Any = None
        self._w = max(1, round(min(self.width, self.height) / 120))  # line width, px
        self._fig: Any = None
        self._image: Any = None
        if mode == "human":
            _check_human()

    # -- data ------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the trail and the last pose (a new episode)."""
        self._n = 0
        self._last = None

    def add(self, state: npt.ArrayLike, position_ned: npt.ArrayLike,
            quaternion_wxyz: npt.ArrayLike, tau: npt.ArrayLike | None = None,
            t: float = 0.0) -> None:
        """Record the vehicle at one time point.

        Args:
            state: (6,) body velocities ``(vx, vy, vz, p, q, r)``, m/s and rad/s.
            position_ned: (3,) position in the NED frame, m.
            quaternion_wxyz: (4,) attitude body→NED, scalar first.
            tau: (6,) applied forces and moments (N, N·m), or None (no force arrow).
            t: Simulated time, s.

        Raises:
            ValueError: A wrong shape or a non-finite value (naming the argument).
        """
        x = _vector("state", state, 6)
        p = _vector("position_ned", position_ned, 3)
        q = _vector("quaternion_wxyz", quaternion_wxyz, 4)
        if np.linalg.norm(q) < 1e-9:
            raise ValueError("quaternion_wxyz: zero quaternion")
        f = None if tau is None else _vector("tau", tau, 6)
        if not np.isfinite(t):
            raise ValueError(f"t: must be finite, got {t}")
        self._trail_buf[self._n % self.trail] = p
        self._n += 1
        self._last = {"state": x, "position": p, "R": rotation_matrix_wxyz(q), "tau": f,
                      "t": float(t)}

    # -- geometry --------------------------------------------------------------------
    def trail_points(self) -> Array:
        """The kept positions (N, 3), oldest first (at most ``trail``)."""
        if self._n <= self.trail:
            return self._trail_buf[: self._n]
        k = self._n % self.trail
        return np.concatenate([self._trail_buf[k:], self._trail_buf[:k]])

    def scale(self, trail: Array | None = None) -> float:
        """Pixels per metre of the next frame: the set scale, zoomed out to fit the trail."""
        s = self.pixels_per_metre
        if self._last is None or self._n < 2:
            return s
        trail = self.trail_points() if trail is None else trail
        rel = (trail - self._last["position"]) @ self.projection.T
        half = np.array([self.width, self.height]) * 0.45
        extent = np.max(np.abs(rel) / half, axis=None) if rel.size else 0.0
        if extent * s > 1.0:
            s = max(1.0 / extent, s / 8.0)
        return float(s)

    def project(self, points_ned: npt.ArrayLike, scale: float | None = None) -> Array:
        """Pixel coordinates (N, 2), ``(column, row)``, of NED points (N, 3) in the next frame."""
        p = np.atleast_2d(np.asarray(points_ned, dtype=np.float64))
        c = self._last["position"] if self._last is not None else np.zeros(3)
        s = self.scale() if scale is None else scale
        uv = (p - c) @ self.projection.T
        return np.stack([self.width / 2 + s * uv[:, 0], self.height / 2 - s * uv[:, 1]], axis=1)

    def _hull_polygon(self, R: Array, s: float, n: int = 40) -> list[float]:
        # Orthographic image of the ellipsoid {c + R diag(h) w : |w| <= 1} is the ellipse
        # {A w} with A = P R diag(h); its boundary is L (cos θ, sin θ), L L^T = A A^T.
        A = self.projection @ R @ np.diag(self.half_sizes)
        L = np.linalg.cholesky(A @ A.T + 1e-12 * np.eye(2))
        th = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        uv = L @ np.stack([np.cos(th), np.sin(th)])
        cx, cy = self.width / 2, self.height / 2
        return np.stack([cx + s * uv[0], cy - s * uv[1]], axis=1).ravel().tolist()

    # -- drawing ---------------------------------------------------------------------
    def _get_font(self) -> Any:
        if self._font is None:
            from matplotlib import get_data_path
            from PIL import ImageFont

            size = max(9, min(self.width, self.height) // 20)
            path = Path(get_data_path()) / "fonts" / "ttf" / "DejaVuSansMono.ttf"
            self._font = (ImageFont.truetype(str(path), size) if path.is_file()
                          else ImageFont.load_default(size=size))
            self._glyphs = {}
            self._advance = self._font.getlength("0")
        return self._font

    def _text(self, img: Any, xy: tuple[float, float], text: str, color: tuple) -> None:
        """Draw ``text`` from cached glyph masks (monospace: one advance per character)."""
        from PIL import Image, ImageDraw

        font = self._get_font()
        cells = []
        for ch in text:
            cell = self._glyphs.get(ch)
            if cell is None:
                m = Image.new("L", (round(self._advance), font.size + 4), 0)
                ImageDraw.Draw(m).text((0, 0), ch, fill=255, font=font)
                cell = self._glyphs[ch] = np.asarray(m)
            cells.append(cell)
        mask = Image.fromarray(np.concatenate(cells, axis=1))
        img.paste(color, (round(xy[0]), round(xy[1])), mask)

    def _background(self) -> Any:
        """The frame's static part: background colour and the north/east/down compass."""
        if self._bg is None:
            from PIL import Image, ImageDraw

            img = Image.new("RGB", (self.width, self.height), COLORS["background"])
            d = ImageDraw.Draw(img)
            fs = self._get_font().size
            o = np.array([6 + 1.6 * fs, self.height - 6 - 1.6 * fs])
            for axis, label, key in ((0, "N", "x"), (1, "E", "y"), (2, "D", "z")):
                uv = self.projection[:, axis] * np.array([1.0, -1.0]) * 1.3 * fs
                d.line([tuple(o), tuple(o + uv)], fill=COLORS[key], width=self._w)
                self._text(img, tuple(o + 1.3 * uv - np.array([0.3, 0.6]) * fs), label,
                           COLORS[key])
            self._bg = img
        return self._bg.copy()

    def frame(self) -> npt.NDArray[np.uint8]:
        """The current view, ``(height, width, 3)`` uint8 (background only before :meth:`add`)."""
        from PIL import ImageDraw

        img = self._background()
        if self._last is None:
            return np.asarray(img)
        d = ImageDraw.Draw(img)
        last = self._last
        c, R, x = last["position"], last["R"], last["state"]
        trail = self.trail_points()
        s = self.scale(trail)
        w = self._w
        self._draw_grid(d, c, s)
        if len(trail) >= 2:
            pts = self.project(trail, s).ravel().tolist()
            d.line(pts, fill=COLORS["trail"], width=w, joint="curve")
        d.polygon(self._hull_polygon(R, s), fill=COLORS["hull"], outline=COLORS["hull_edge"])
        centre = (self.width / 2, self.height / 2)
        ends = self.project(c + (R * np.array([self.axis_length, self.axis_length / 2,
                                               self.axis_length / 2])).T, s)
        for j in (2, 1, 0):  # z, y, then x (the nose) on top
            d.line([centre, tuple(ends[j])], fill=COLORS["xyz"[j]], width=w + 1)
        self._arrow(d, c, R @ x[:3] * self.velocity_scale, s, COLORS["velocity"], w + 1)
        if last["tau"] is not None:
            self._arrow(d, c, R @ last["tau"][:3] * self.force_scale, s, COLORS["force"], w)
        self._draw_overlay(img, d, s)
        return np.asarray(img)

    def _arrow(self, d: Any, c: Array, vec: Array, s: float, color: tuple, w: int) -> None:
        a, b = self.project(np.stack([c, c + vec]), s)
        length = float(np.hypot(*(b - a)))
        if length < 1.5:
            return
        d.line([tuple(a), tuple(b)], fill=color, width=w)
        u = (b - a) / length
        n = np.array([-u[1], u[0]])
        head = min(0.35 * length, 3.0 + 3.0 * w)
        d.polygon([tuple(b), tuple(b - head * u + 0.5 * head * n),
                   tuple(b - head * u - 0.5 * head * n)], fill=color)

    def _draw_grid(self, d: Any, c: Array, s: float) -> None:
        # Lines every `step` metres (1, 2 or 5 times a power of ten, >= 30 px apart) in the
        # horizontal plane through the vehicle; fixed in the world, they slide past as it moves.
        base = 10.0 ** np.floor(np.log10(30.0 / s))
        step = min(m * base for m in (1.0, 2.0, 5.0, 10.0) if m * base * s >= 30.0)
        span = 0.75 * np.hypot(self.width, self.height) / s
        k = int(np.ceil(2 * span / step)) + 1
        ticks = np.floor((c[:2] - span) / step)[:, None] * step + step * np.arange(k)
        ends = np.empty((2, k, 2, 3))
        ends[..., 2] = c[2]
        ends[0, :, :, 0] = ticks[0][:, None]  # lines of constant north
        ends[0, :, :, 1] = c[1] + np.array([-span, span])
        ends[1, :, :, 1] = ticks[1][:, None]  # lines of constant east
        ends[1, :, :, 0] = c[0] + np.array([-span, span])
        px = self.project(ends.reshape(-1, 3), s).reshape(-1, 4)
        for row in px.tolist():
            d.line(row, fill=COLORS["grid"], width=1)

    def _draw_overlay(self, img: Any, d: Any, s: float) -> None:
        x = self._last["state"]
        fs = self._get_font().size
        lines = (f"t   {self._last['t']:.2f} s", f"|v| {np.linalg.norm(x[:3]):.3f} m/s",
                 f"|ω| {np.linalg.norm(x[3:]):.3f} rad/s")
        for i, line in enumerate(lines):
            self._text(img, (4, 3 + i * (fs + 2)), line, COLORS["text"])
        # scale bar: 1, 2 or 5 times a power of ten metres, at most 80 px long
        base = 10.0 ** np.floor(np.log10(80.0 / s))
        bar = max(m * base for m in (1.0, 2.0, 5.0) if m * base * s <= 80.0)
        px = bar * s
        y0, x1 = self.height - 6, self.width - 6
        d.line([(x1 - px, y0), (x1, y0)], fill=COLORS["text"], width=self._w)
        self._text(img, (x1 - px, y0 - fs - 5), f"{bar:g} m", COLORS["text"])

    # -- human mode ------------------------------------------------------------------
    def show(self) -> None:
        """Put the current frame in a window (``mode="human"``); keeps to ``fps``.

        Raises:
            RuntimeError: Not in human mode, or no display / no interactive backend.
        """
        if self.mode != "human":
            raise RuntimeError("show: the renderer was made with mode='rgb_array'; use "
                               "mode='human' for a window")
        _check_human()
        import matplotlib.pyplot as plt

        frame = self.frame()
        if self._fig is None or not plt.fignum_exists(self._fig.number):
            self._fig = plt.figure("auv_gym", figsize=(self.width / 80, self.height / 80),
                                   dpi=80)
            ax = self._fig.add_axes((0, 0, 1, 1))
            ax.set_axis_off()
            self._image = ax.imshow(frame)
            plt.show(block=False)
        else:
            self._image.set_data(frame)
        plt.pause(1.0 / self.fps)

    def close(self) -> None:
        """Close the window, if one is open; the renderer can still make frames."""
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None
            self._image = None


def _check_human() -> None:
    if not has_display():
        raise RuntimeError("render_mode='human' needs a display (DISPLAY and WAYLAND_DISPLAY "
                           "are unset); use render_mode='rgb_array' (frames as arrays, e.g. "
                           "for gymnasium.wrappers.RecordVideo) or 'rerun' (recordings)")
    import matplotlib
    from matplotlib.backends import BackendFilter, backend_registry

    backend = matplotlib.get_backend()
    if backend.lower() in backend_registry.list_builtin(BackendFilter.NON_INTERACTIVE):
        raise RuntimeError(f"render_mode='human' needs an interactive matplotlib backend, "
                           f"got {backend!r} (set MPLBACKEND, e.g. to TkAgg or QtAgg)")
