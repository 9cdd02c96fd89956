"""``usvdash sim``: render a scenario to an MP4, a ground-truth file and a telemetry CSV.

The USV follows the target with the built-in pursuit law on the truth (usvdash.sim.pursuit),
so the clip shows what a tracker would see on a chasing boat.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from usvdash.errors import ConfigError
from usvdash.sim.options import add_world_arguments, check_duration, check_world_arguments, world_settings

TELEMETRY_FIELDS = ["frame", "t_s", "x_m", "y_m", "psi_rad", "u_m_s", "v_m_s", "r_rad_s", "roll_rad",
                    "pitch_rad", "heave_m", "target_x_m", "target_y_m", "target_psi_rad", "target_u_m_s",
                    "thrust_left_n", "thrust_right_n", "lidar_range_m", "lidar_bearing_rad", "visibility"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_world_arguments(parser)
    parser.add_argument("--duration-s", type=float, default=20.0, help="simulated seconds (default 20)")
    parser.add_argument("--fps", type=float, help="frames per second (default: sim.camera.fps)")
    parser.add_argument("--out", required=True, help="output folder (video.mp4, groundtruth.txt, telemetry.csv)")


def run(args: argparse.Namespace) -> int:
    duration = check_duration("--duration-s", args.duration_s)
    check_world_arguments(args)
    if args.fps is not None and not 1 <= args.fps <= 120:
        raise ConfigError(f"--fps must be in 1..120, got {args.fps}")
    import cv2  # here, not at the top: --help and bad options load neither OpenCV nor the world
    from tqdm import tqdm

    from usvdash.config import load_settings
    from usvdash.sim.pursuit import pursuit
    from usvdash.sim.world import World

    settings = world_settings(load_settings(args.config).sim, args)
    fps = settings.camera.fps if args.fps is None else args.fps
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    world = World(settings)
    n_frames = max(1, round(duration * fps))
    size = (settings.camera.width_px, settings.camera.height_px)
    video = cv2.VideoWriter(str(out / "video.mp4"), cv2.VideoWriter.fourcc(*"mp4v"), fps, size)
    if not video.isOpened():
        raise ConfigError(f"cannot write an MP4 to '{out / 'video.mp4'}' (OpenCV has no mp4v writer here)")
    try:
        with open(out / "groundtruth.txt", "w") as gt, open(out / "telemetry.csv", "w", newline="") as tel:
            rows = csv.writer(tel)
            rows.writerow(TELEMETRY_FIELDS)
            for i in tqdm(range(n_frames), desc="sim", unit="frame"):
                frame = world.render()
                video.write(frame.image)
                b = frame.gt_box
                gt.write("0,0,0,0\n" if b is None else f"{b.x:.2f},{b.y:.2f},{b.w:.2f},{b.h:.2f}\n")
                usv, tgt, thr, lid = world.usv, world.target, world.applied_thrust, world.lidar()
                rows.writerow([i, f"{usv.t_s:.4f}", *(f"{v:.4f}" for v in (
                    usv.x_m, usv.y_m, usv.psi_rad, usv.u_m_s, usv.v_m_s, usv.r_rad_s, usv.roll_rad,
                    usv.pitch_rad, world.heave_m, tgt.x_m, tgt.y_m, tgt.psi_rad, tgt.u_m_s,
                    thr.left_n, thr.right_n)),
                    "" if lid.range_m is None else f"{lid.range_m:.3f}",
                    "" if lid.bearing_rad is None else f"{lid.bearing_rad:.4f}", frame.visibility])
                world.step(pursuit(usv, tgt, world.hull), 1.0 / fps)
    finally:
        video.release()
    print(f"wrote {n_frames} frames to {out}/video.mp4, groundtruth.txt, telemetry.csv")
    return 0
