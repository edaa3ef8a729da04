"""deploy/search_view.py: the search view's coverage that docs/perception.md quotes, and the default tilt's."""

import math

from deploy.generator import HARD
from deploy.search_view import default_intrinsics, floor_reach, main, ring_deg
from services.common.geometry import RobotGeometry
from services.perception.active_camera import ActiveCameraConfig

GEOMETRY = RobotGeometry()


def test_the_table_of_the_docs():
    k = default_intrinsics()
    assert [ring_deg(k, GEOMETRY, math.radians(d)) for d in (-25, -35, -40)] == [50, 125, 180]
    assert floor_reach(k, GEOMETRY, math.radians(-25)) == (0.24, None)  # to the horizon
    assert floor_reach(k, GEOMETRY, math.radians(-35))[1] == 4.54
    assert floor_reach(k, GEOMETRY, math.radians(-40))[1] == 2.21
    behind = [floor_reach(k, GEOMETRY, math.radians(d), GEOMETRY.pan_limit)[0] for d in (-25, -35, -40)]
    assert behind == [0.40, 0.30, 0.25]  # the head at its stop, over the base


def test_a_steeper_tilt_sees_more_of_the_base_side_and_less_far():
    k = default_intrinsics()
    rings = [ring_deg(k, GEOMETRY, math.radians(d)) for d in range(-25, -41, -3)]
    fars = [floor_reach(k, GEOMETRY, math.radians(d))[1] or math.inf for d in range(-25, -41, -3)]
    assert rings == sorted(rings) and fars == sorted(fars, reverse=True)


def test_the_default_search_view_covers_the_floor_from_near_the_base_to_beyond_the_bench_starts():
    """The active camera's doc, "from about 0.25 m to the horizon": past the hard generator's farthest start plus
    what its fastest object covers in two sweeps."""
    near, far = floor_reach(default_intrinsics(), GEOMETRY, ActiveCameraConfig().search_tilt)
    farthest_start = HARD.distance[1] + HARD.speed[1] * 2 * 1.6
    assert near <= 0.25 and (far is None or far > farthest_start)


def test_behind_the_base_a_steeper_tilt_sees_nearer_and_still_past_the_bench_starts():
    """docs/perception.md, "The tilt behind": with the head at its pan limit, -35 deg sees the floor behind from
    nearer than the search tilt does, and as far as the farthest start plus two sweeps of the fastest object."""
    k, c = default_intrinsics(), ActiveCameraConfig()
    near, far = floor_reach(k, GEOMETRY, math.radians(-35), GEOMETRY.pan_limit)
    assert near < floor_reach(k, GEOMETRY, c.search_tilt, GEOMETRY.pan_limit)[0]
    assert far is not None and far > HARD.distance[1] + HARD.speed[1] * 2 * 1.6


def test_the_default_search_tilt_sees_the_base_side_only_ahead(capsys):
    """The known limit of the default (docs/perception.md): beside the spinning base the far view sees nothing."""
    assert ring_deg(default_intrinsics(), GEOMETRY, ActiveCameraConfig().search_tilt) < 90
    assert main(["--tilts", "-25"]) == 0
    assert capsys.readouterr().out.splitlines()[1].split() == ["-25", "50", "0.24", "horizon", "0.4"]
