"""Both detectors on synthetic images with the object at known sub-pixel positions."""

from __future__ import annotations

import numpy as np
import pytest

from deploy.evaluation.synthetic_images import SquareObject, render_scene
from services.perception.colour_blob import ColourBlobDetector
from services.perception.detectors import make_detector
from services.perception.representative_blocks import BlockConfig, RepresentativeBlockDetector, refine_peak

SIZES_PX = (4, 6, 10, 20)  # ~1.5 m .. ~0.3 m at 160x120; doubled at 320x240 below


def _error(detection, u, v) -> float:
    assert detection.found, detection
    return float(np.hypot(detection.u - u, detection.v - v))


def _positions(k, n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform([0.3 * k.width, 0.3 * k.height], [0.7 * k.width, 0.7 * k.height], (n, 2))


@pytest.mark.parametrize("size", SIZES_PX)
def test_colour_centroid_is_sub_pixel(k_any, size):
    scale = k_any.width / 160
    detector = ColourBlobDetector()
    errors = []
    for i, (u, v) in enumerate(_positions(k_any, 12, seed=size)):
        image = render_scene(k_any.width, k_any.height, [SquareObject(u, v, size * scale)], seed=i)
        found = detector.detect(image)
        errors.append(_error(found, u, v))
        assert 0.0 < found.score <= 1.0
    assert max(errors) < 0.5
    assert np.sqrt(np.mean(np.square(errors))) < 0.2


def test_colour_merges_a_face_cut_in_four_by_the_pattern():
    # a 5 px dark band across the whole face splits the orange into four blobs: one object, one centroid
    obj = SquareObject(70.3, 50.6, 24.0, cross_width=0.2, cross_extent=1.0)
    found = ColourBlobDetector().detect(render_scene(160, 120, [obj]))
    assert _error(found, obj.u, obj.v) < 0.5
    assert found.bbox[2] >= 23 and found.bbox[3] >= 23


def _track(detector, k, path, size, **scene):
    """Feed the frames of an object moving along ``path``, predicting from the last detection."""
    errors, predicted = [], None
    for i, (u, v) in enumerate(path):
        image = render_scene(k.width, k.height, [SquareObject(u, v, size, **scene)], seed=i)
        found = detector.detect(image, predicted)
        errors.append(_error(found, u, v))
        predicted = (found.u, found.v)
    return np.array(errors)


def _path(k, n=25, step=0.83, seed=0):
    rng = np.random.default_rng(seed)
    start = np.array([0.45 * k.width + 0.37, 0.5 * k.height - 0.21])
    return start + np.cumsum(rng.uniform(-step, step, (n, 2)), axis=0)


@pytest.mark.parametrize("size", SIZES_PX)
def test_blocks_track_with_sub_pixel_error(k_any, size):
    scale = k_any.width / 160
    errors = _track(RepresentativeBlockDetector(), k_any, _path(k_any, seed=size), size * scale)
    assert errors.max() < 0.5
    assert np.sqrt(np.mean(errors**2)) < 0.25


@pytest.mark.parametrize("size", [4.0, 10.0])
def test_the_confirming_silhouette_refines_the_block_vote(k160, size):
    """Step 6: the colour silhouette's centroid, where it confirms the match, is finer than the blocks' vote
    (about half the error on these paths; the rendered world shows the same, deploy/bench_perception)."""
    path = _path(k160, seed=int(size))
    refined = _track(RepresentativeBlockDetector(), k160, path, size)
    voted = _track(RepresentativeBlockDetector(BlockConfig(refine_with_silhouette=False)), k160, path, size)
    assert np.sqrt(np.mean(refined**2)) < 0.7 * np.sqrt(np.mean(voted**2))


@pytest.mark.parametrize("refine", [True, False])
def test_a_template_learned_on_an_object_cut_by_the_border_is_re_anchored_on_its_whole_view(k160, refine):
    """The object enters the view: acquired half cut by the left border (its visible centroid 2-3 px off its
    centre), then whole. From the first whole frame on, the detections are sub-pixel again."""
    size, v = 10.0, 60.2
    path = [(1.0 + 1.3 * i, v) for i in range(10)]  # centre 1 px inside the border, moving right
    detector = RepresentativeBlockDetector(BlockConfig(refine_with_silhouette=refine))
    predicted, errors = None, []
    for i, (u, _) in enumerate(path):
        found = detector.detect(render_scene(160, 120, [SquareObject(u, v, size)], seed=i), predicted)
        errors.append(_error(found, u, v) if found.found else None)
        predicted = (found.u, found.v) if found.found else None
    assert errors[0] is not None and errors[0] > 1.5  # the cut view's centroid is the visible part's
    whole = next(i for i, (u, _) in enumerate(path) if u - size / 2 > 0.5)
    assert max(errors[whole:]) < 0.5


def test_blocks_survive_appearance_changes(k160):
    # the pattern alternates between frames (a turning cube): the match degrades, re-learning keeps it
    rng = np.random.default_rng(3)
    predicted, errors = None, []
    detector = RepresentativeBlockDetector()
    for i, (u, v) in enumerate(_path(k160, n=30)):
        obj = SquareObject(u, v, 8.0, cross_extent=float(rng.choice([0.6, 1.0])), cross_width=rng.uniform(0.15, 0.3))
        found = detector.detect(render_scene(160, 120, [obj], seed=i), predicted)
        errors.append(_error(found, u, v))
        predicted = (found.u, found.v)
    assert max(errors) < 0.5


def test_blocks_learned_from_a_supplied_box_without_colour(k160):
    """The paper's start: the camera stares at the initial object, given as a box; no colour model at all."""
    detector = RepresentativeBlockDetector(BlockConfig(colour=None))
    u0, v0, size = 80.0, 60.0, 10.0
    first = render_scene(160, 120, [SquareObject(u0, v0, size)])
    assert detector.learn(first, (75, 55, 11, 11), centre=(u0, v0))
    errors = _track(detector, k160, _path(k160, n=15) - [0.45 * 160 + 0.37 - u0, 0.5 * 120 - 0.21 - v0], size)
    assert errors.max() < 0.5


def test_blocks_re_learn_as_the_object_grows(k160):
    detector = RepresentativeBlockDetector()
    sizes = np.linspace(6.0, 16.0, 30)  # approaching: ~1.0 m -> 0.4 m
    predicted, errors = None, []
    for i, size in enumerate(sizes):
        u, v = 70.3 + 0.4 * i, 64.6 - 0.3 * i
        found = detector.detect(render_scene(160, 120, [SquareObject(u, v, size)], seed=i), predicted)
        errors.append(_error(found, u, v))
        predicted = (found.u, found.v)
    assert max(errors) < 0.5
    assert max(detector.object_box) >= 14  # the template followed the size


def _scene_with_distractor():
    target = SquareObject(50.4, 70.7, 6.0)
    decoy = SquareObject(115.2, 40.3, 11.0, cross_width=0.0)  # bigger, plain orange, no pattern
    return target, [target, decoy]


def test_colour_takes_the_biggest_blob_unless_told_where_to_look():
    target, objects = _scene_with_distractor()
    image = render_scene(160, 120, objects)
    colour = ColourBlobDetector()
    assert _error(colour.detect(image), 115.2, 40.3) < 0.5  # the decoy: nothing tells them apart
    assert _error(colour.detect(image, (52.0, 69.0)), target.u, target.v) < 0.5


@pytest.mark.parametrize("gated", [True, False], ids=["gated", "ungated"])
def test_blocks_survive_a_distractor(gated):
    target, objects = _scene_with_distractor()
    detector = RepresentativeBlockDetector()
    # learn the target alone ("the camera stares at the initial object"), then the decoy comes into view
    detector.detect(render_scene(160, 120, [target]), (target.u, target.v))
    predicted = (target.u, target.v)
    for i, step in enumerate(np.linspace(0.0, 6.0, 10)):
        moved = SquareObject(target.u + step, target.v - 0.5 * step, target.size)
        found = detector.detect(render_scene(160, 120, [moved, objects[1]], seed=i), predicted if gated else None)
        assert _error(found, moved.u, moved.v) < 0.5
        predicted = (found.u, found.v)


@pytest.mark.parametrize("name", ["colour", "blocks"])
def test_nothing_there_is_not_found(name):
    detector = make_detector(name)
    floor = render_scene(160, 120, [])
    assert not detector.detect(floor).found
    assert not detector.detect(floor, (80.0, 60.0)).found
    speck = render_scene(160, 120, [SquareObject(80.0, 60.0, 1.2)])  # a pixel's worth of orange: not the object
    missed = detector.detect(speck)
    assert not missed.found and np.isnan(missed.u)


def test_blocks_lose_the_object_when_it_is_outside_the_gate():
    detector = RepresentativeBlockDetector()
    obj = SquareObject(40.0, 60.0, 6.0)
    assert detector.detect(render_scene(160, 120, [obj])).found
    jumped = render_scene(160, 120, [SquareObject(130.0, 60.0, 6.0)])
    assert not detector.detect(jumped, (40.0, 60.0)).found  # gated: 90 px away is not where we look
    assert _error(detector.detect(jumped, None), 130.0, 60.0) < 0.5  # ungated search finds it again


def test_parabola_refinement_finds_the_vertex():
    cols = np.arange(7.0)
    surface = -((cols[None, :] - 3.3) ** 2) - 0.5 * (np.arange(5.0)[:, None] - 1.8) ** 2
    col, row = refine_peak(surface, 2, 3)
    assert col == pytest.approx(3.3) and row == pytest.approx(1.8)
    assert refine_peak(surface, 0, 3)[1] == 0  # on the edge: no refinement


def test_make_detector_by_name():
    assert make_detector("colour").name == "colour"
    blocks = make_detector("blocks", gate_fraction=0.2, colour={"min_area": 4})
    assert blocks.config.gate_fraction == 0.2 and blocks.config.colour.min_area == 4
    with pytest.raises(ValueError, match="unknown detector 'sift'"):
        make_detector("sift")
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['gate'\]"):
        make_detector("blocks", gate=3)
