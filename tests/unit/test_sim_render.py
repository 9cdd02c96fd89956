"""Camera renderer: determinism, ground-truth boxes, horizon tilt, haze contrast, visibility states."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from scipy.stats import theilslopes

from usvdash.config import SimSettings
from usvdash.sim import World, apply_preset
from usvdash.types import CameraFrame, Thrust

PLAIN: dict[str, dict[str, Any]] = {
    "sea": {"state": "calm", "gain": 0.0, "severity": 0.0},
    "camera": {"noise_sigma": 0.0, "droplets": 0, "splash_rate_hz": 0.0},
    "visibility": {"kind": "clear", "glint_gain": 0.0},
    "target": {"scenario": "line", "speed_m_s": 0.0, "hull_bgr": (0, 0, 255), "cabin_bgr": (0, 255, 0)},
}


def plain(**target: Any) -> SimSettings:
    data = {k: dict(v) for k, v in PLAIN.items()}
    data["target"].update(target)
    return SimSettings.model_validate(data)


def boat_pixels(world: World) -> tuple[np.ndarray, CameraFrame]:
    frame = world.render()
    empty = world.render(include_boats=False)
    diff = np.abs(frame.image.astype(int) - empty.image.astype(int)).max(axis=2)
    return diff > 8, frame


def test_same_seed_gives_identical_frames_and_other_seeds_differ() -> None:
    s = apply_preset(SimSettings(), "storm")
    s = s.model_copy(update={"target": s.target.model_copy(update={"distractors": 2, "scenario": "evasive"})})
    frames = []
    for seed in (7, 7, 8):
        world = World(s, seed=seed)
        imgs = []
        for _ in range(4):
            world.step(Thrust(20, 22), 0.5)
            imgs.append(world.render().image)
        frames.append(np.stack(imgs))
    assert np.array_equal(frames[0], frames[1])
    assert not np.array_equal(frames[0], frames[2])


@pytest.mark.parametrize(("distance_m", "heading_rad", "lateral_m"), [
    (6.0, 0.0, 0.0), (15.0, 0.8, 2.0), (30.0, -2.0, -4.0), (10.0, math.pi / 2, 3.0)])
def test_gt_box_encloses_the_boat_pixels_within_one_pixel(
        distance_m: float, heading_rad: float, lateral_m: float) -> None:
    world = World(plain(start_distance_m=distance_m))
    boat = world.target_boat
    boat.y_m, boat.psi_rad = lateral_m, heading_rad
    mask, frame = boat_pixels(world)
    ys, xs = np.nonzero(mask)
    assert frame.visibility == "visible" and len(xs) > 20
    box = frame.gt_box
    assert box is not None
    x0, x1, y0, y1 = xs.min(), xs.max() + 1, ys.min(), ys.max() + 1  # pixel edges
    # Every boat pixel lies inside the box grown by 1 px ...
    # (OpenCV fills a pixel whose centre is within half a pixel of the edge: compare centres.)
    cx0, cy0, cx1, cy1 = x0 + 0.5, y0 + 0.5, x1 - 0.5, y1 - 0.5
    assert box.x - 1 <= cx0 and box.y - 1 <= cy0 and cx1 <= box.x + box.w + 1 and cy1 <= box.y + box.h + 1
    # ... and the box is tight: a sharp bow may leave a sub-pixel sliver undrawn, nothing more.
    for drawn, truth in ((x0, box.x), (y0, box.y), (x1, box.x + box.w), (y1, box.y + box.h)):
        assert abs(drawn - truth) <= 2.0, (drawn, truth)
    assert world.ground_truth_box() == (frame.gt_box, frame.visibility)  # the cheap path agrees


def _horizon_angle_deg(img: np.ndarray) -> float:
    """Per column: the strongest sky-to-sea step, located to sub-pixel as the crossing of the
    level midway between 4 rows above and below; then a robust (Theil-Sen) line through them."""
    g = img.astype(float).mean(axis=2)
    cols, rows = [], []
    for c in range(20, img.shape[1] - 20, 4):
        step = g[:-2, c] - g[2:, c]
        r = int(np.argmax(step[4:-4])) + 5  # step[i] straddles row i + 1
        mid = 0.5 * (g[r - 4, c] + g[r + 4, c])
        below = r - 3 + int(np.argmax(g[r - 3 : r + 4, c] < mid))
        a, b = g[below - 1, c], g[below, c]
        cols.append(c + 0.5)
        rows.append(below - 0.5 + (a - mid) / (a - b))  # row centres are at index + 0.5
    slope = theilslopes(rows, cols)[0]
    return math.degrees(math.atan(slope))


def test_horizon_tilt_matches_the_imu_roll() -> None:
    s = plain(start_distance_m=200.0)
    s = s.model_copy(update={"sea": s.sea.model_copy(update={"state": "rough", "gain": 1.0, "severity": 6.0})})
    world = World(s, seed=3)
    checked = 0
    for _ in range(40):
        world.step(Thrust(20, 20), 0.1)
        roll = world.imu().roll_rad
        if abs(math.degrees(roll)) < 1.0:
            continue
        img = world.render(include_boats=False).image
        # Positive roll lifts the port (left) side, so the horizon drops on the left: v falls with u.
        assert _horizon_angle_deg(img) == pytest.approx(-math.degrees(roll), abs=0.5)
        checked += 1
    assert checked >= 5


def test_target_contrast_falls_as_dust_visibility_falls() -> None:
    contrasts = []
    for vis_m in (1000.0, 200.0, 50.0, 15.0):
        world = World(plain(start_distance_m=20.0, hull_bgr=(60, 60, 60), cabin_bgr=(30, 30, 30)))
        world.set_environment(visibility="dust", visibility_m=vis_m)
        frame = world.render()
        empty = world.render(include_boats=False).image
        b = frame.gt_box
        assert b is not None
        roi = (slice(int(b.y), int(b.y + b.h)), slice(int(b.x), int(b.x + b.w)))
        contrasts.append(float(np.abs(frame.image[roi].astype(int) - empty[roi].astype(int)).mean()))
    assert all(a > b for a, b in zip(contrasts, contrasts[1:], strict=False)), contrasts
    assert contrasts[-1] < 0.5 * contrasts[0]


def test_visibility_states() -> None:
    world = World(plain(start_distance_m=15.0))
    assert world.ground_truth_box()[1] == "visible"
    world.target_boat.x_m = -15.0  # behind the camera
    assert world.ground_truth_box() == (None, "out_of_view")
    world.target_boat.x_m, world.target_boat.y_m = 15.0, 8.5  # at the left edge of a 60 deg view
    box, vis = world.ground_truth_box()
    assert vis == "partly_out_of_view" and box is not None and box.x == 0.0
    world.target_boat.x_m, world.target_boat.y_m = 400.0, 0.0
    assert world.ground_truth_box()[1] == "too_small"
    frame = world.render()
    assert frame.visibility == "too_small" and frame.image.shape == (480, 640, 3)


def test_waves_hide_part_of_a_distant_boat() -> None:
    s = apply_preset(SimSettings(), "rough")
    s = s.model_copy(update={"target": s.target.model_copy(update={"start_distance_m": 35.0, "speed_m_s": 0.0})})
    world = World(s, seed=2)
    fractions = []
    for _ in range(30):
        world.step(Thrust.zero(), 0.2)
        fractions.append(world.render_with_cover()[1])
    assert min(fractions) < 0.9 and max(fractions) > 0.3


def test_resolution_and_intrinsics() -> None:
    s = SimSettings.model_validate({"camera": {"width_px": 1280, "height_px": 720, "hfov_deg": 60.0}})
    frame = World(s).render()
    assert frame.image.shape == (720, 1280, 3) and frame.image.dtype == np.uint8
    assert frame.intrinsics.fx_px == pytest.approx(640 / math.tan(math.radians(30)))


def test_runtime_visibility_change_reaches_the_renderer() -> None:
    world = World(plain(start_distance_m=15.0))
    clear = world.render().image
    world.set_environment(visibility="fog", visibility_m=100.0)
    fog = world.render().image
    sky_clear, sky_fog = clear[:100].reshape(-1, 3).mean(axis=0), fog[:100].reshape(-1, 3).mean(axis=0)
    assert sky_clear[0] - sky_clear[2] > 40  # blue sky (BGR)
    assert abs(sky_fog[0] - sky_fog[2]) < 15  # grey fog


def test_reset_replays_the_same_run() -> None:
    s = apply_preset(SimSettings(), "storm")
    world = World(s, seed=11)
    first = []
    for _ in range(3):
        world.step(Thrust(18, 20), 0.4)
        first.append((world.usv, world.target, world.render().image))
    world.reset(seed=11)
    assert world.t_s == 0.0 and world.usv.x_m == 0.0
    for usv, target, img in first:
        world.step(Thrust(18, 20), 0.4)
        assert world.usv == usv and world.target == target
        assert np.array_equal(world.render().image, img)
