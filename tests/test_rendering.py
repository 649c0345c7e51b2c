"""The software renderer (rgb_array / human frames): geometry against analytic projections.

Oracles: the camera's definition written out here (not taken from the renderer), rotations
built from axis-angle formulas, and the colours of what is drawn read off the pixels.
"""

from __future__ import annotations

import numpy as np
import pytest

from auv_gym import rendering
from auv_gym.rendering import COLORS, Renderer

S = 40.0  # pixels per metre in these tests
ZERO6 = np.zeros(6)


def quat(axis, angle):
    """Unit quaternion (w, x, y, z) of a rotation by ``angle`` about ``axis`` (body→NED)."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.r_[np.cos(angle / 2), np.sin(angle / 2) * a]


def camera(az_deg, el_deg):
    """Screen right and up (NED) of the camera, as the module docstring defines them."""
    az, el = np.radians(az_deg), np.radians(el_deg)
    right = np.array([-np.sin(az), np.cos(az), 0.0])
    up = np.array([np.cos(az) * np.sin(el), np.sin(az) * np.sin(el), -np.cos(el)])
    return right, up


def pixels(frame, color, tol=0):
    """(row, col) of the pixels of ``color``."""
    d = np.abs(frame.astype(int) - np.asarray(color)).max(axis=2)
    return np.argwhere(d <= tol)


def near_centre(px, r, radius):
    cy, cx = r.height / 2, r.width / 2
    return px[np.hypot(px[:, 0] - cy, px[:, 1] - cx) < radius]


def farthest(px, r):
    cy, cx = r.height / 2, r.width / 2
    return px[np.argmax(np.hypot(px[:, 0] - cy, px[:, 1] - cx))]


def map_view(**kw):
    return Renderer(320, 240, pixels_per_metre=S, azimuth_deg=0.0, elevation_deg=90.0, **kw)


@pytest.mark.parametrize("yaw, expected", [
    (0.0, (120 - S * 1.2, 160)),          # body x = north: up on a map
    (np.pi / 2, (120, 160 + S * 1.2)),    # yaw 90° (about down): east, to the right
    (np.pi, (120 + S * 1.2, 160)),        # south
])
def test_nose_on_a_map_view_points_where_the_heading_says(yaw, expected):
    r = map_view()
    r.add(ZERO6, [3.0, -2.0, 5.0], quat([0, 0, 1], yaw))
    tip = farthest(near_centre(pixels(r.frame(), COLORS["x"]), r, 80), r)
    assert r.axis_length == pytest.approx(1.2)
    assert np.allclose(tip, expected, atol=2.5), (tip, expected)


@pytest.mark.parametrize("az, el", [(-35.0, 30.0), (20.0, 60.0), (0.0, 0.0)])
def test_nose_of_a_pitched_up_vehicle_lands_on_the_projected_pixel(az, el):
    # Pitch +90° about body y: the nose points up (-down), NED (0, 0, -L).
    r = Renderer(320, 240, pixels_per_metre=S, azimuth_deg=az, elevation_deg=el)
    r.add(ZERO6, [0.0, 0.0, 0.0], quat([0, 1, 0], np.pi / 2))
    right, up = camera(az, el)
    nose = np.array([0.0, 0.0, -r.axis_length])
    expected = (120 - S * up @ nose, 160 + S * right @ nose)  # (row, col)
    tip = farthest(near_centre(pixels(r.frame(), COLORS["x"]), r, 80), r)
    assert np.allclose(tip, expected, atol=2.5), (tip, expected)
    assert np.allclose(r.project(nose)[0], expected[::-1], atol=1e-9)


def test_hull_silhouette_matches_sampled_ellipsoid_points():
    # Oracle: points sampled on the ellipsoid surface, rotated and projected by hand.
    az, el = -35.0, 30.0
    q = quat([0.3, -0.5, 0.8], 1.1)
    r = Renderer(320, 240, pixels_per_metre=S, azimuth_deg=az, elevation_deg=el)
    r.add(ZERO6, [0.0, 0.0, 0.0], q)
    frame = r.frame()
    w, x, y, z = q
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    u = np.random.default_rng(0).normal(size=(20000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    pts = (u * np.array([0.8, 0.16, 0.16])) @ R.T
    right, up = camera(az, el)
    rows, cols = 120 - S * pts @ up, 160 + S * pts @ right
    hull = near_centre(np.concatenate([pixels(frame, COLORS["hull"]),
                                       pixels(frame, COLORS["hull_edge"])]), r, 80)
    # the axes are drawn over the hull, so compare the extents on both sides
    assert abs(hull[:, 0].min() - rows.min()) < 3 or abs(hull[:, 0].max() - rows.max()) < 3
    assert abs(hull[:, 1].min() - cols.min()) < 3 and abs(hull[:, 1].max() - cols.max()) < 3


@pytest.mark.parametrize("direction, side", [((1, 0, 0), "below"), ((0, 1, 0), "left"),
                                             ((-1, 0, 0), "above")])
def test_trail_lies_behind_the_moving_vehicle(direction, side):
    # Camera follows the vehicle: moving north on a map leaves the trail below it, etc.
    r = map_view(trail=50)
    for k in range(11):
        r.add(ZERO6, 0.2 * k * np.asarray(direction, float), quat([0, 0, 1], 0.0), t=0.1 * k)
    trail = pixels(r.frame(), COLORS["trail"])
    assert len(trail) > 20
    rows, cols = trail[:, 0] - 120, trail[:, 1] - 160
    far = np.hypot(rows, cols) > 40  # beyond the hull
    assert far.sum() > 10
    if side == "below":
        assert np.all(rows[far] > 0) and np.max(rows) == pytest.approx(2 * S, abs=2.5)
    elif side == "above":
        assert np.all(rows[far] < 0) and np.min(rows) == pytest.approx(-2 * S, abs=2.5)
    else:
        assert np.all(cols[far] < 0) and np.min(cols) == pytest.approx(-2 * S, abs=2.5)


def test_reset_forgets_the_trail():
    r = map_view()
    for k in range(5):
        r.add(ZERO6, [0.3 * k, 0, 0], quat([0, 0, 1], 0.0))
    assert len(pixels(r.frame(), COLORS["trail"])) > 0
    r.reset()
    assert np.array_equal(r.frame(), map_view().frame())  # as new: background and compass
    r.add(ZERO6, [5.0, 0, 0], quat([0, 0, 1], 0.0))
    assert len(pixels(r.frame(), COLORS["trail"])) == 0


def test_velocity_arrow_is_the_body_velocity_turned_into_ned():
    # Heading east (yaw 90°), surging at 0.5 m/s: the arrow points east, 2 m/(m/s) long.
    r = map_view(velocity_scale=2.0)
    r.add([0.5, 0, 0, 0, 0, 0], [0, 0, 0], quat([0, 0, 1], np.pi / 2))
    arrow = near_centre(pixels(r.frame(), COLORS["velocity"]), r, 100)
    assert len(arrow) > 10
    assert np.all(arrow[:, 1] >= 160 - 2)
    assert arrow[:, 1].max() == pytest.approx(160 + S * 1.0, abs=2.5)
    assert np.all(np.abs(arrow[:, 0] - 120) <= 8)


def test_force_arrow_follows_tau_and_is_absent_without_it():
    r = map_view(force_scale=0.05)
    r.add(ZERO6, [0, 0, 0], quat([0, 0, 1], 0.0), tau=[0, -20, 0, 0, 0, 0])  # to port: west
    arrow = pixels(r.frame(), COLORS["force"])
    assert arrow[:, 1].min() == pytest.approx(160 - S * 1.0, abs=2.5)
    r.add(ZERO6, [0, 0, 0], quat([0, 0, 1], 0.0))
    assert len(pixels(r.frame(), COLORS["force"])) == 0


def test_scale_zooms_out_to_keep_the_trail_in_the_frame_down_to_an_eighth():
    r = map_view(trail=500)
    for k in range(100):
        r.add(ZERO6, [0.1 * k, 0, 0], quat([0, 0, 1], 0.0))  # 9.9 m north
    s = r.scale()
    assert s < S
    px = r.project(np.array([[0.0, 0, 0]]))[0]
    assert 0 <= px[1] < r.width and 0 <= px[0] < r.height  # the start is in view
    for k in range(100, 2000):
        r.add(ZERO6, [0.1 * k, 0, 0], quat([0, 0, 1], 0.0))
    assert r.scale() == pytest.approx(S / 8)


def test_frames_are_uint8_images_and_deterministic():
    def run():
        r = Renderer(200, 100)
        for k in range(20):
            r.add(np.full(6, 0.1), [0.05 * k, 0.02 * k, 0.01 * k], quat([1, 2, 3], 0.05 * k),
                  tau=np.ones(6), t=0.1 * k)
        return r.frame()

    a, b = run(), run()
    assert a.shape == (100, 200, 3) and a.dtype == np.uint8
    assert np.array_equal(a, b)
    r = Renderer(200, 100)
    r.add(np.full(6, 0.1), [0, 0, 0], quat([1, 2, 3], 0.0), t=1.0)
    f1 = r.frame()
    r.add(np.full(6, 0.1), [0, 0, 0], quat([1, 2, 3], 0.0), t=2.0)
    changed = np.argwhere(np.any(r.frame() != f1, axis=2))
    assert len(changed) > 0 and changed[:, 0].max() < 20  # only the text (time) changed


@pytest.mark.parametrize("call, match", [
    (lambda r: r.add(np.zeros(5), [0, 0, 0], [1, 0, 0, 0]), "state"),
    (lambda r: r.add(ZERO6, [0, np.nan, 0], [1, 0, 0, 0]), "position_ned"),
    (lambda r: r.add(ZERO6, [0, 0, 0], [0, 0, 0, 0]), "quaternion_wxyz"),
    (lambda r: r.add(ZERO6, [0, 0, 0], [1, 0, 0, 0], tau=[1, 2]), "tau"),
    (lambda r: r.add(ZERO6, [0, 0, 0], [1, 0, 0, 0], t=np.inf), "t"),
])
def test_bad_input_names_the_argument(call, match):
    with pytest.raises(ValueError, match=f"^{match}:"):
        call(Renderer())


@pytest.mark.parametrize("kw, match", [
    ({"width": 0}, "width"), ({"height": 2.5}, "height"), ({"trail": 1}, "trail"),
    ({"mode": "rerun"}, "mode"), ({"pixels_per_metre": -1.0}, "pixels_per_metre"),
    ({"elevation_deg": 100.0}, "elevation_deg"), ({"fps": 0.0}, "fps"),
])
def test_bad_settings_name_the_setting(kw, match):
    with pytest.raises(ValueError, match=f"^{match}:"):
        Renderer(**kw)


def test_human_mode_without_a_display_says_so(monkeypatch):
    monkeypatch.setattr(rendering.sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match=r"needs a display.*rgb_array"):
        Renderer(mode="human")
    r = Renderer()
    with pytest.raises(RuntimeError, match="mode='human'"):
        r.show()
    r.close()  # nothing open: a no-op


def test_human_mode_with_a_non_interactive_backend_says_so(monkeypatch):
    import matplotlib

    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(matplotlib, "get_backend", lambda: "agg")
    with pytest.raises(RuntimeError, match="interactive matplotlib backend"):
        Renderer(mode="human")
