"""The paper's "optimal representative blocks" (section 5, Fig. 7), in the reading we defend.

The paper matches the object by a few *representative blocks* for real-time speed, after the camera "stares at
the initial object", and says no more. Our reading, step by step:

1. **Learn online from the initial object.** The template is the object's box (from the colour detector, or a
   box supplied by the caller: the initial stare) plus a margin of half its size. The *reference centre* is the
   colour detector's sub-pixel silhouette centroid (or the box centre), so what we track is the object's
   silhouette centre, the point the ground-plane map wants.
2. **Two feature channels.** Matching runs on ``f(x) = (a . rgb(x), luminance(x))`` with ``a`` the unit vector
   from the mean colour of the surround to the mean colour of the object (a Fisher direction without
   covariance; luminance when the two are too close). The orange cube and a mid-grey floor have the same
   luminance, so grey-level matching alone would see only the pattern; the colour channel alone sees the
   silhouette but maps the dark pattern onto the floor's level, which makes the cross-patterned face look the
   same half a face over. Together they separate object, pattern and floor.
3. **Choose the optimal blocks.** Candidate ``b x b`` blocks (``b`` ~ 0.6 of the object's size, odd, 5..15 px)
   inside the template are ranked by *gradient energy* ``E = mean |grad f|^2`` over the block (flat blocks
   cannot be located); the best few (after non-maximum suppression) are then scored by *distinctiveness*
   ``D = E / E_max * (1 - S)``, where ``S`` is the block's *self-similarity*: its highest normalised
   cross-correlation at shifts of 2 px up to one block size in the learning frame. An edge block slides along
   its edge (high ``S``: the aperture problem) and a block of a repeated pattern matches its neighbour; a
   corner or a pattern end does not. (Look-alikes farther away are the gate's and the vote's business.)
   The ``n`` blocks of highest ``D`` are kept with their offsets ``o_i`` from the reference centre.
4. **Match, gated.** Each block is correlated (``TM_CCOEFF_NORMED``: zero-mean NCC, invariant to gain and
   offset of ``f``) with the new frame at the positions within ``R = gate_fraction * width`` of where the
   prediction puts it (a radius that follows the resolution: the angular motion between frames, not the
   object's size, sets how far it can move). Its NCC peak ``s`` is refined to sub-pixel by a parabola through
   the peak and its two neighbours on each axis, ``delta = (s[-1] - s[+1]) / (2 (s[-1] - 2 s[0] + s[+1]))``,
   and votes for the centre ``c_i = p_i - o_i``. Without a prediction each colour blob (up to three) is tried
   as the prediction and the best-scoring match wins (the whole frame when there is no colour detector): faster
   than a full-frame correlation, and immune to an orange distractor that lacks the object's pattern.
5. **Vote.** The candidate with the most others within ``max(inlier_px, size_change * size)`` wins (blocks of
   an object that grew disagree by up to that much). The centre comes from the agreeing blocks by the
   NCC-weighted least-squares fit of ``p_i = c + s o_i``, a shift plus a scale, so growth since learning does
   not bias it. ``score = sum of the agreeing blocks' NCC / n`` (a block that disagrees counts 0): an NCC in
   [0, 1]. Below ``threshold``, or with fewer than two agreeing blocks, the object is not found.
6. **Refine.** The blocks say *where the object is* (and which orange thing it is); the colour silhouette in a
   window around the match says *where its centre is* more finely: its chroma-weighted centroid has sub-pixel
   resolution where a block vote, one parabola per block, is a pixel's fraction off (at 160x120, 0.41 against
   0.75 cm at 1 m and 1.5 against 2.1 cm at 2 m on the ground, ``deploy/bench_perception``). So when the
   silhouette confirms the match (within ``max(1.5, 0.25 size)`` px) the detection reports its centroid
   (``refine_with_silhouette``); the score stays the blocks'. The silhouette is what the world's mask shows,
   the visible part under the arm too, which the pipeline's occlusion model corrects (occlusion.py).
7. **Re-learn.** A template learned on a silhouette cut by the image border (the object entering the view) has
   its reference on the visible part's centroid, off the object's by what the border cut (3 cm on the ground,
   seen at acquisition): it is re-learned on the first whole silhouette around a match. Otherwise a template
   goes stale as the object grows in view or turns. After an accepted match (every
   ``size_check_every`` frames, and whenever the score is low) the colour silhouette is measured in a window
   around it. If it confirms the position and either the apparent size changed by more than ``size_change``
   (and by more than the pixel a box's quantisation makes) or the score decayed below ``refresh_score``, the
   template is re-learned there, re-anchored on the silhouette centroid (so re-learning does not drift).
8. **Lost.** With no template, or when the match fails, the colour detector re-acquires the object inside the
   same gate (the largest blob, without a prediction) and the template is learned from it: a distractor
   outside the gate is never taken while the prediction holds.

Cost: ``n`` correlations of a ``b x b x 2`` block over a ``(2R + b)^2`` window, a colour pass over a window
around the match every few frames; learning adds ``energy_candidates`` small correlations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from .colour_blob import ColourBlobConfig, ColourBlobDetector
from .detection import BBox, Pixel, PixelDetection
from .images import crop_around, validate_image

_LUMINANCE = np.array([0.299, 0.587, 0.114], np.float32)
_SEEDS = 3  # colour blobs tried as predictions when there is none


@dataclass(frozen=True)
class BlockConfig:
    n_blocks: int = 4
    block_fraction: float = 0.6  # block edge / object size
    min_block: int = 5  # px, odd
    max_block: int = 15  # px, odd
    margin_fraction: float = 0.5  # template margin around the object box / object size
    min_margin: int = 3  # px
    energy_candidates: int = 10  # blocks kept on gradient energy before the self-similarity test
    gate_fraction: float = 0.1  # search radius around the prediction / image width
    inlier_px: float = 1.0  # a block agrees with the vote within this distance
    threshold: float = 0.5  # minimum score to report "found"
    refresh_score: float = 0.7  # re-learn when a confirmed match scores below this ...
    size_change: float = 0.08  # ... or when the apparent size changed by this fraction
    size_check_every: int = 3  # frames between silhouette measurements while the score stays high
    refine_with_silhouette: bool = True  # report the confirming colour silhouette's centroid (step 6)
    colour: ColourBlobConfig | None = field(default_factory=ColourBlobConfig)  # None: no bootstrap


@dataclass(frozen=True)
class _Block:
    patch: np.ndarray  # b x b x 2 float32 in the feature channels
    offset: np.ndarray  # (2,) block centre minus reference centre, (du, dv) px


@dataclass(frozen=True)
class _Template:
    axes: np.ndarray  # (3, 2): rgb -> feature channels (a, luminance)
    blocks: tuple[_Block, ...]
    box: tuple[int, int]  # the object's apparent width, height at learning, px
    cut: bool = False  # learned from a silhouette touching the image border: its centre is the visible part's

    @property
    def size(self) -> int:
        return max(self.box)

    @property
    def reach(self) -> float:
        """How far from the centre any block pixel lies: the window needed around the gate."""
        return max(float(np.abs(b.offset).max()) + b.patch.shape[0] / 2 for b in self.blocks)


def _project(window: np.ndarray, axes: np.ndarray) -> np.ndarray:
    return (window.reshape(-1, 3).astype(np.float32) @ axes).reshape(*window.shape[:2], axes.shape[1])


def _ncc(channels: np.ndarray, patch: np.ndarray) -> np.ndarray:
    """Zero-mean NCC of ``patch`` at every position; flat windows (0/0) read as "no match"."""
    return cv2.patchNaNs(cv2.matchTemplate(channels, patch, cv2.TM_CCOEFF_NORMED), -1.0)


def _parabola_offset(minus: float, centre: float, plus: float) -> float:
    curvature = minus - 2.0 * centre + plus
    return 0.0 if curvature >= 0.0 else float(np.clip((minus - plus) / (2.0 * curvature), -0.5, 0.5))


def refine_peak(surface: np.ndarray, row: int, col: int) -> tuple[float, float]:
    """Sub-pixel ``(col, row)`` of a peak of ``surface`` by separable parabola fits (edges: no refinement)."""
    h, w = surface.shape
    dc = _parabola_offset(*surface[row, col - 1 : col + 2]) if 0 < col < w - 1 else 0.0
    dr = _parabola_offset(*surface[row - 1 : row + 2, col]) if 0 < row < h - 1 else 0.0
    return col + dc, row + dr


def fit_centre(positions: np.ndarray, offsets: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Centre ``c`` of the weighted least-squares fit ``p_i = c + s o_i`` (a shift and a scale ``s``).

    ``s = sum w (p_i - p_bar).(o_i - o_bar) / sum w |o_i - o_bar|^2``, ``c = p_bar - s o_bar`` (bars: weighted
    means). Fitting the scale keeps an object that grew since learning from pulling the centre towards the
    side with more blocks; with offsets too close together to see a scale, ``s = 1`` (the weighted mean).
    """
    w = weights / weights.sum()
    p_bar, o_bar = w @ positions, w @ offsets
    spread = offsets - o_bar
    moment = float(w @ (spread * spread).sum(axis=1))
    scale = 1.0 if moment < 1.0 else float(np.clip(w @ ((positions - p_bar) * spread).sum(axis=1) / moment, 0.8, 1.25))
    return p_bar - scale * o_bar


def _touches_border(bbox: BBox, image: np.ndarray) -> bool:
    """Whether the box comes within a pixel of the image's border (the object may go on beyond it: a pixel the
    border cuts shows less of the object's colour than the mask needs)."""
    x, y, w, h = bbox
    return x <= 1 or y <= 1 or x + w >= image.shape[1] - 1 or y + h >= image.shape[0] - 1


def _odd(x: float, lo: int, hi: int) -> int:
    return int(np.clip(2 * (x // 2) + 1, lo, hi))


def _strongest(values: np.ndarray, count: int, separation: int) -> list[tuple[int, int]]:
    """Greedy non-maximum suppression: up to ``count`` positive maxima at least ``separation`` apart."""
    values = values.copy()
    picked = []
    while len(picked) < count:
        row, col = np.unravel_index(int(np.argmax(values)), values.shape)
        if not values[row, col] > 0:
            break
        picked.append((int(row), int(col)))
        values[max(0, row - separation) : row + separation + 1, max(0, col - separation) : col + separation + 1] = 0
    return picked


class RepresentativeBlockDetector:
    """Online-learned representative blocks matched by gated NCC (see the module docstring)."""

    name = "blocks"

    def __init__(self, config: BlockConfig | None = None) -> None:
        self.config = config or BlockConfig()
        self._colour = ColourBlobDetector(self.config.colour) if self.config.colour else None
        self._template: _Template | None = None
        self._since_check = 0  # accepted matches since the silhouette was last measured

    @property
    def object_box(self) -> tuple[int, int] | None:
        """The apparent (width, height) of the object the current template was learned from."""
        return None if self._template is None else self._template.box

    def reset(self) -> None:
        self._template = None
        self._since_check = 0

    # ---------------------------------------------------------------- learning

    def learn(self, image: np.ndarray, bbox: BBox, centre: Pixel | None = None) -> bool:
        """Learn the template from the object in ``bbox`` ("stare at the initial object").

        ``centre`` (the reference the detections report) defaults to the box centre. Returns False, keeping
        the old template, when no usable block fits (a box cut by the image border, a flat object).
        """
        image = validate_image(image)
        x, y, w, h = (int(c) for c in bbox)
        if w <= 0 or h <= 0 or x < 0 or y < 0 or x + w > image.shape[1] or y + h > image.shape[0]:
            raise ValueError(f"bbox {bbox} is empty or outside the {image.shape[1]}x{image.shape[0]} image")
        centre = (x + (w - 1) / 2.0, y + (h - 1) / 2.0) if centre is None else centre
        c = self.config
        size = max(w, h)
        b = _odd(c.block_fraction * size, c.min_block, c.max_block)
        margin = max(c.min_margin, math.ceil(c.margin_fraction * size))
        # the template plus one block of context on each side, for the self-similarity test
        context, x0, y0 = crop_around(image, centre[0], centre[1], size / 2 + margin + b)
        axes = np.stack([self._colour_axis(context, (x - x0, y - y0, w, h), margin), _LUMINANCE], axis=1)
        channels = _project(context, axes)
        tx0, ty0 = max(0, x - margin - x0), max(0, y - margin - y0)
        tx1 = min(context.shape[1], x + w + margin - x0)
        ty1 = min(context.shape[0], y + h + margin - y0)
        centres = self._choose_blocks(channels, (tx0, ty0, tx1 - tx0, ty1 - ty0), b)
        if not centres:
            return False
        r = b // 2
        blocks = tuple(
            _Block(
                channels[row - r : row + r + 1, col - r : col + r + 1].copy(),
                np.array([x0 + col - centre[0], y0 + row - centre[1]]),
            )
            for row, col in centres
        )
        self._template = _Template(axes, blocks, (w, h), _touches_border(bbox, image))
        return True

    @staticmethod
    def _colour_axis(context: np.ndarray, box: BBox, margin: int) -> np.ndarray:
        """Unit rgb direction from the surround's mean colour to the object's (luminance if too close)."""
        x, y, w, h = box
        ring = context[max(0, y - margin) : y + h + margin, max(0, x - margin) : x + w + margin]
        inside = context[y : y + h, x : x + w].reshape(-1, 3).astype(np.float32)
        total = ring.reshape(-1, 3).astype(np.float32).sum(0)
        n_ring = ring.shape[0] * ring.shape[1] - inside.shape[0]
        if n_ring <= 0:
            return _LUMINANCE
        d = inside.mean(0) - (total - inside.sum(0)) / n_ring
        norm = float(np.linalg.norm(d))
        return _LUMINANCE if norm < 8.0 else (d / norm).astype(np.float32)

    def _choose_blocks(self, channels: np.ndarray, template: BBox, b: int) -> list[tuple[int, int]]:
        """Centres (row, col in ``channels``) of the ``n_blocks`` most distinctive blocks in ``template``."""
        tx, ty, tw, th = template
        r = b // 2
        if tw < b or th < b:
            return []
        region = channels[ty : ty + th, tx : tx + tw]
        gx = cv2.Sobel(region, cv2.CV_32F, 1, 0, ksize=3)
        gy = cv2.Sobel(region, cv2.CV_32F, 0, 1, ksize=3)
        energy = cv2.boxFilter((gx * gx + gy * gy).sum(axis=2), -1, (b, b))
        valid = np.zeros(energy.shape, np.float32)
        valid[r : th - r, r : tw - r] = energy[r : th - r, r : tw - r]
        candidates = _strongest(valid, self.config.energy_candidates, max(1, b // 3))
        if not candidates:
            return []
        e_max = float(valid[candidates[0]])
        ranked = []
        for row, col in candidates:
            crow, ccol = ty + row, tx + col
            ranked.append(
                (float(valid[row, col]) / e_max * (1.0 - self._self_similarity(channels, crow, ccol, b)), crow, ccol)
            )
        ranked.sort(reverse=True)
        return [(row, col) for _, row, col in ranked[: self.config.n_blocks]]

    @staticmethod
    def _self_similarity(channels: np.ndarray, row: int, col: int, b: int) -> float:
        """Highest NCC of the block at (row, col) with itself shifted by 2 px up to ``b`` px."""
        r = b // 2
        patch = channels[row - r : row + r + 1, col - r : col + r + 1]
        around, x0, y0 = crop_around(channels, col, row, r + b)
        surface = _ncc(around, patch)
        own_row, own_col = row - r - y0, col - r - x0  # the block's own position in ``surface``
        surface[max(0, own_row - 1) : own_row + 2, max(0, own_col - 1) : own_col + 2] = -1.0
        return max(0.0, float(surface.max()))

    # ---------------------------------------------------------------- matching

    def _gate(self, width: int) -> float:
        return self.config.gate_fraction * width

    def detect(self, image: np.ndarray, predicted: Pixel | None = None) -> PixelDetection:
        image = validate_image(image)
        matched = PixelDetection.missing(self.name)
        if self._template is not None:
            matched = self._match(image, predicted) if predicted is not None else self._search(image)
            if matched.found:
                return self._confirm(image, matched)
        acquired = self._acquire(image, predicted)
        return acquired if acquired.found else matched

    def _search(self, image: np.ndarray) -> PixelDetection:
        """No prediction: the best match gated at each colour blob (the whole frame without colour)."""
        if self._colour is None:
            return self._match(image, None)
        tries = [self._match(image, blob.pixel) for blob in self._colour.candidates(image, None, _SEEDS)]
        return max(tries, key=lambda d: (d.found, d.score), default=PixelDetection.missing(self.name))

    def _match(self, image: np.ndarray, predicted: Pixel | None) -> PixelDetection:
        t = self._template
        gate = self._gate(image.shape[1])
        if predicted is None:
            window, x0, y0 = image, 0, 0
        else:
            window, x0, y0 = crop_around(image, predicted[0], predicted[1], gate + t.reach)
        channels = _project(window, t.axes)
        votes = [self._vote(channels, block, predicted, (x0, y0), gate) for block in t.blocks]
        return self._tally([v for v in votes if v is not None], len(t.blocks))

    @staticmethod
    def _vote(channels: np.ndarray, block: _Block, predicted: Pixel | None, origin, gate: float):
        """One block's (matched centre (2,), offset, NCC) from its gated window; None if it does not fit."""
        b = block.patch.shape[0]
        r = b // 2
        x0, y0 = origin
        if predicted is not None:
            # the block's own window: its expected centre (in ``channels``) plus the gate and its half size
            ex, ey = predicted[0] + block.offset[0] - x0, predicted[1] + block.offset[1] - y0
            channels, wx0, wy0 = crop_around(channels, ex, ey, gate + r)
            x0, y0 = x0 + wx0, y0 + wy0
        if channels.shape[0] < b or channels.shape[1] < b:
            return None
        surface = _ncc(channels, block.patch)
        row, col = np.unravel_index(int(np.argmax(surface)), surface.shape)
        col_f, row_f = refine_peak(surface, row, col)
        # surface[i, j] puts the block's centre at (x0 + j + r, y0 + i + r)
        return np.array([x0 + col_f + r, y0 + row_f + r]), block.offset, float(surface[row, col])

    def _tally(self, votes, n_blocks: int) -> PixelDetection:
        """Voting, then the centre from the agreeing blocks (module docstring, step 5)."""
        if not votes:
            return PixelDetection.missing(self.name)
        positions = np.array([p for p, _, _ in votes])
        offsets = np.array([o for _, o, _ in votes])
        ncc = np.clip([s for _, _, s in votes], 0.0, 1.0)
        centres = positions - offsets
        # blocks of an object that grew by ds disagree by ds |o_i - o_j|: tolerate what re-learning tolerates
        tolerance = max(self.config.inlier_px, self.config.size_change * self._template.size)
        agree = np.hypot(*(centres[:, None, :] - centres[None, :, :]).T) <= tolerance
        support = agree.sum(axis=1) + agree @ ncc / (n_blocks + 1)  # most votes; ties to the higher NCC
        inliers = agree[int(np.argmax(support))]
        score = float(ncc[inliers].sum()) / n_blocks
        if score < self.config.threshold or inliers.sum() < min(2, n_blocks):
            return PixelDetection.missing(self.name, score)
        u, v = fit_centre(positions[inliers], offsets[inliers], np.maximum(ncc[inliers], 1e-6))
        w, h = self._template.box
        bbox = (round(u - (w - 1) / 2), round(v - (h - 1) / 2), w, h)
        return PixelDetection(True, float(u), float(v), score, self.name, bbox)

    # ------------------------------------------------------- re-learn / re-acquire

    def _confirm(self, image: np.ndarray, found: PixelDetection) -> PixelDetection:
        """Steps 6-7 after an accepted match: the silhouette's centroid reported, the template re-learned."""
        self._since_check += 1
        stale = found.score < self.config.refresh_score
        # growth is slow (a few % a frame): measuring the silhouette every few frames sees it in time
        check = stale or self._since_check >= self.config.size_check_every
        if self._colour is None or not (check or self.config.refine_with_silhouette or self._template.cut):
            return found
        if self._template.cut and (whole := self._reanchor(image, found)) is not None:
            return whole
        silhouette = self._silhouette(image, found)
        if check:
            self._since_check = 0
            if silhouette is not None:
                self._maybe_relearn(image, silhouette, stale)
        if silhouette is None or not self.config.refine_with_silhouette:
            return found
        return PixelDetection(True, silhouette.u, silhouette.v, found.score, self.name, silhouette.bbox)

    def _reanchor(self, image: np.ndarray, found: PixelDetection) -> PixelDetection | None:
        """A template learned on a cut silhouette has its reference centre off by what the border cut: re-learn
        on the first whole silhouette around the match, however far its centre is from the blocks' vote, and
        report it; None while the object is still cut."""
        silhouette = self._colour.detect_near(image, (found.u, found.v), 2 * self._template.size + 2)
        if not silhouette.found or _touches_border(silhouette.bbox, image):
            return None
        if not self.learn(image, silhouette.bbox, (silhouette.u, silhouette.v)):
            return None
        return PixelDetection(True, silhouette.u, silhouette.v, found.score, self.name, silhouette.bbox)

    def _silhouette(self, image: np.ndarray, found: PixelDetection) -> PixelDetection | None:
        """The colour silhouette around a match, if it confirms it (its centroid near the match's)."""
        size = self._template.size
        silhouette = self._colour.detect_near(image, (found.u, found.v), 2 * size + 2)
        if not silhouette.found:
            return None
        if math.hypot(silhouette.u - found.u, silhouette.v - found.v) > max(1.5, 0.25 * size):
            return None
        return silhouette

    def _maybe_relearn(self, image: np.ndarray, silhouette: PixelDetection, stale: bool) -> None:
        """Re-learn on the confirming silhouette when the template went stale or the object grew."""
        # a box is whole pixels: one pixel of change is quantisation, not growth
        size = self._template.size
        grown = abs(max(silhouette.bbox[2:]) - size) > max(1.0, self.config.size_change * size)
        if grown or stale:
            self.learn(image, silhouette.bbox, (silhouette.u, silhouette.v))

    def _acquire(self, image: np.ndarray, predicted: Pixel | None) -> PixelDetection:
        """Learn the template afresh from the colour blob nearest the prediction (the largest without)."""
        if self._colour is None:
            return PixelDetection.missing(self.name)
        # the whole frame (a window could cut an object of unknown size), then gated by distance
        seen = self._colour.detect(image, predicted)
        if not seen.found:
            return PixelDetection.missing(self.name)
        if predicted is not None:
            size = max(seen.bbox[2:]) if self._template is None else self._template.size
            if math.hypot(seen.u - predicted[0], seen.v - predicted[1]) > self._gate(image.shape[1]) + size:
                return PixelDetection.missing(self.name)
        if not self.learn(image, seen.bbox, (seen.u, seen.v)):
            return PixelDetection.missing(self.name)
        return self._match(image, (seen.u, seen.v))
