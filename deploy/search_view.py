"""What the search's view covers at a given tilt: the numbers behind docs/perception.md, "The search's tilt".

The camera model of perception (services/perception/camera_model.py) at the scenario's default camera (160 x 120,
60 deg vertical field of view) and robot, the robot at the origin facing +x, the head panned to each bearing:

- ``ring``: the widest bearing (from straight ahead, either side) up to which the top of an object just outside
  the circle the base sweeps as it spins on the spot (``hypot(base_half) + object_radius`` from the axle) is on the
  image with its line of sight passing above the base box, at every bearing in between;
- ``near`` and ``far``: the nearest and farthest object centre straight ahead on the image (``far`` is None when
  the image reaches the horizon: farther than ``HORIZON_M``);
- ``behind``: the nearest object centre on the image, seen over the base, with the head at its pan limit (where
  the sweep holds it while the search turn carries it round, perception/active_camera.py).

    .venv/bin/python -m deploy.search_view --tilts -25 -30 -35 -38 -40
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from services.common.camera import Intrinsics
from services.common.config import CameraSection
from services.common.geometry import RobotGeometry
from services.perception.camera_model import camera_pose
from services.perception.ground import project_point

ROBOT = (0.0, 0.0, 0.0)
HORIZON_M = 20.0  # an image that shows the floor this far ahead shows it to the horizon
STEP_DEG = 5  # bearings tried for the ring
STEP_M = 0.01  # distances tried ahead


def default_intrinsics() -> Intrinsics:
    camera = CameraSection()
    return Intrinsics.from_fov(camera.width, camera.height, math.radians(camera.fov_deg))


def on_image(k: Intrinsics, geometry: RobotGeometry, pan: float, tilt: float, point) -> bool:
    pose = camera_pose(ROBOT, pan, tilt, geometry)
    u, v, in_front = project_point(np.asarray(point, float), k, pose.position, pose.R)
    return bool(in_front and k.contains(u, v))


def seen_over_the_base(k: Intrinsics, geometry: RobotGeometry, pan: float, tilt: float, point) -> bool:
    """``point`` is on the image and the straight line from the optical centre to it passes above the base box."""
    if not on_image(k, geometry, pan, tilt, point):
        return False
    start = camera_pose(ROBOT, pan, tilt, geometry).position
    top = geometry.base_clearance + geometry.base_height
    half_length, half_width = geometry.base_half
    line = start + np.linspace(0.0, 1.0, 200)[:, None] * (np.asarray(point, float) - start)
    inside = (np.abs(line[:, 0]) <= half_length) & (np.abs(line[:, 1]) <= half_width) & (line[:, 2] <= top)
    return not inside.any()


def beside_the_spinning_base(geometry: RobotGeometry, bearing: float) -> np.ndarray:
    """The top of an object just outside the circle the base sweeps as it turns on the spot, at ``bearing``."""
    radius = math.hypot(*geometry.base_half) + geometry.object_radius
    return np.array([radius * math.cos(bearing), radius * math.sin(bearing), geometry.object_size])


def ring_deg(k: Intrinsics, geometry: RobotGeometry, tilt: float) -> int | None:
    """The widest bearing, deg, up to which the ring is seen on both sides (module doc); None: not even ahead."""
    widest = None
    for deg in range(0, 181, STEP_DEG):
        for side in (1.0, -1.0):
            bearing = side * math.radians(deg)
            if not seen_over_the_base(k, geometry, bearing, tilt, beside_the_spinning_base(geometry, bearing)):
                return widest
        widest = deg
    return widest


def floor_reach(
    k: Intrinsics, geometry: RobotGeometry, tilt: float, pan: float = 0.0
) -> tuple[float | None, float | None]:
    """Nearest and farthest object centre on the image along the head's bearing ``pan``, its line of sight over
    the base, m (far None: to the horizon)."""
    distances = np.arange(STEP_M, HORIZON_M + STEP_M, STEP_M)
    along = np.array([math.cos(pan), math.sin(pan), 0.0])
    centre = np.array([0.0, 0.0, geometry.object_size / 2])
    seen = [d for d in distances if seen_over_the_base(k, geometry, pan, tilt, centre + d * along)]
    if not seen:
        return None, None
    far = None if seen[-1] >= HORIZON_M else round(float(seen[-1]), 2)
    return round(float(seen[0]), 2), far


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tilts", type=float, nargs="+", default=[-25.0, -30.0, -35.0, -38.0, -40.0], metavar="DEG")
    args = ap.parse_args(argv)
    k, geometry = default_intrinsics(), RobotGeometry()
    print("tilt_deg  ring_deg  near_m  far_m    behind_m")
    for deg in args.tilts:
        tilt = math.radians(deg)
        near, far = floor_reach(k, geometry, tilt)
        behind = floor_reach(k, geometry, tilt, geometry.pan_limit)[0]
        print(
            f"{deg:8g}  {ring_deg(k, geometry, tilt)!s:>8}  {near!s:>6}  {'horizon' if far is None else far!s:>7}"
            f"  {behind!s:>8}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
