"""``usvdash sheet``: a contact sheet PNG of the simulator's conditions (shown in the README).

One tile per data-set condition (usvdash.sim.dataset.CONDITIONS), each after a few seconds of
the built-in pursuit, labelled with the condition and its sea/visibility settings.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from usvdash.errors import ConfigError
from usvdash.sim.options import check_duration

if TYPE_CHECKING:  # OpenCV, numpy, the settings and the world load in run(): --help stays light
    import numpy as np

    from usvdash.config import SimSettings

TILE_PX = (400, 300)
DEFAULT_OUT = "out/conditions.png"
"""Not the README's tracked docs/img/conditions.png: refreshing that is a deliberate --out."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default=DEFAULT_OUT,
                        help=f"PNG to write (default {DEFAULT_OUT}; the README's picture is"
                             " docs/img/conditions.png)")
    parser.add_argument("--seed", type=int, default=1, help="world seed for every tile")
    parser.add_argument("--at-s", type=float, default=4.0, help="simulated seconds before each snapshot")
    parser.add_argument("--columns", type=int, default=4, help="tiles per row")


def contact_sheet(base_settings: SimSettings, seed: int, at_s: float, columns: int) -> np.ndarray:
    """The sheet as a BGR image."""
    import cv2
    import numpy as np
    from tqdm import tqdm

    from usvdash.sim.dataset import CONDITIONS
    from usvdash.sim.pursuit import pursuit
    from usvdash.sim.world import World

    tiles = []
    for name, make in tqdm(CONDITIONS.items(), desc="sheet", unit="tile"):
        settings, chase = make(base_settings)
        world = World(settings, seed=seed)
        dt = 1.0 / settings.camera.fps
        for _ in range(round(at_s / dt)):
            world.step(pursuit(world.usv, world.target, world.hull) if chase else world.applied_thrust, dt)
        tile = cv2.resize(world.render().image, TILE_PX, interpolation=cv2.INTER_AREA)
        vis = settings.visibility
        label = f"{name}: sea {settings.sea.state}, {vis.kind}"
        label += f" {vis.visibility_m:g} m" if vis.visibility_m else ""
        cv2.rectangle(tile, (0, 0), (TILE_PX[0], 26), (0, 0, 0), -1)
        cv2.putText(tile, label, (8, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(tile)
    while len(tiles) % columns:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.hstack(tiles[i : i + columns]) for i in range(0, len(tiles), columns)]
    return np.vstack(rows)


def run(args: argparse.Namespace) -> int:
    check_duration("--at-s", args.at_s)
    if not 1 <= args.columns <= 8:
        raise ConfigError(f"--columns must be in 1..8, got {args.columns}")
    out = Path(args.out)
    if out.suffix.lower() != ".png":
        raise ConfigError(f"--out must name a .png file, got '{out}'")
    import cv2

    from usvdash.config import load_settings

    sheet = contact_sheet(load_settings(args.config).sim, args.seed, args.at_s, args.columns)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), sheet, [cv2.IMWRITE_PNG_COMPRESSION, 9]):
        raise ConfigError(f"could not write '{out}'")
    print(f"wrote {out} ({sheet.shape[1]}x{sheet.shape[0]})")
    return 0
