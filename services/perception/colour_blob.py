"""Colour/blob detector: the object is the saturated orange blob; its centre is a sub-pixel weighted centroid.

1. **Mask.** HSV threshold on the object's hue band with minimum saturation and value. The floor (grey/green)
   and the robot (grey/dark) fail it on hue or saturation; the object's dark pattern fails it on value, so it
   leaves holes and gaps in the mask. A 3x3 closing bridges the one-pixel gaps the pattern leaves at small size.
2. **Blob.** 8-connected components of the mask; the seed is the component nearest the prediction (or the
   largest when there is none). Components within half the seed's size of it are merged in: a pattern band
   wider than the closing (the object seen close up) splits the orange into pieces of one object.
3. **Centre.** The centroid ``(u, v) = sum w_i x_i / sum w_i`` over the blob and its one-pixel rim, with weights
   that estimate how much of each pixel the object covers, so that the centre has sub-pixel resolution:
   pixels inside the blob's filled silhouette (pattern included) weigh 1; rim pixels weigh their *orange
   chroma* ``c(x) = x . d / (d . d)`` with ``d = colour - mean(colour)`` (so ``c`` is 0 for any grey, 1 for the
   object colour and linear in the mixture a partly covered pixel shows), normalised by the blob's own
   90th-percentile chroma (which takes out the shading) and clipped to [0, 1]. Partial coverage thereby moves
   the centroid by the covered fraction, as the segmentation mask's centroid does.
4. **Score** = colour purity (mean HSV saturation of the blob, in [0, 1]) x ``A / (A + A_half)`` with ``A``
   the blob's area in pixels: a big pure orange blob scores near 1, a few washed-out pixels near 0. Below
   ``min_area`` or ``threshold`` the object is not found.

Speed: the HSV conversion and threshold run on the whole frame; labelling and everything after it only on the
mask's bounding box, which is a few pixels round the object. ``candidates`` lists several blobs (nearest or
largest first), which the block matcher uses as seeds when it has no prediction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .detection import Pixel, PixelDetection
from .images import crop_around, validate_image

OBJECT_RGB = (235, 90, 20)
_CLOSE_3x3 = np.ones((3, 3), np.uint8)


@dataclass(frozen=True)
class ColourBlobConfig:
    colour: tuple[int, int, int] = OBJECT_RGB  # RGB of the object's base colour
    hue_range: tuple[int, int] = (0, 25)  # OpenCV hue (degrees / 2); lo > hi wraps through red
    min_saturation: int = 110  # 0..255
    min_value: int = 60  # 0..255; keeps the dark pattern out of the mask
    min_area: int = 3  # pixels
    half_score_area: float = 6.0  # pixels: the area at which the size factor of the score is 1/2
    threshold: float = 0.25  # minimum score to report "found"


class ColourBlobDetector:
    """HSV blob detector with a coverage-weighted sub-pixel centroid (see the module docstring)."""

    name = "colour"

    def __init__(self, config: ColourBlobConfig | None = None) -> None:
        self.config = config or ColourBlobConfig()
        d = np.asarray(self.config.colour, float) - np.mean(self.config.colour)
        if not np.any(d):
            raise ValueError("colour must not be grey: the chroma weight needs a hue")
        self._chroma_axis = (d / d.dot(d)).astype(np.float32)

    def reset(self) -> None:
        """Stateless: nothing to forget."""

    def detect(self, image: np.ndarray, predicted: Pixel | None = None) -> PixelDetection:
        blobs = self.candidates(image, predicted, limit=1)
        return blobs[0] if blobs else PixelDetection.missing(self.name)

    def detect_near(self, image: np.ndarray, centre: Pixel, half: float) -> PixelDetection:
        """``detect`` restricted to the window within ``half`` pixels of ``centre`` (image coordinates)."""
        window, x0, y0 = crop_around(image, centre[0], centre[1], half)
        found = self.detect(window, (centre[0] - x0, centre[1] - y0))
        return found.shifted(x0, y0) if found.found else found

    def candidates(self, image: np.ndarray, predicted: Pixel | None = None, limit: int = 3) -> list[PixelDetection]:
        """Up to ``limit`` found blobs, nearest to ``predicted`` first (largest first without one)."""
        image = validate_image(image)
        hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
        # labelling only the mask's bounding box (plus a one-pixel rim), usually a few pixels, is what makes
        # this fast
        x, y, w, h = cv2.boundingRect(self._mask(hsv))
        if w == 0:
            return []
        x0, y0 = max(0, x - 1), max(0, y - 1)
        box = np.s_[y0 : y + h + 1, x0 : x + w + 1]
        near = None if predicted is None else (predicted[0] - x0, predicted[1] - y0)
        return [blob.shifted(x0, y0) for blob in self._blobs(image[box], hsv[box], near, limit)]

    def _mask(self, hsv: np.ndarray) -> np.ndarray:
        c = self.config
        lo, hi = c.hue_range
        bands = [(lo, hi)] if lo <= hi else [(lo, 179), (0, hi)]
        mask = cv2.inRange(hsv, (bands[0][0], c.min_saturation, c.min_value), (bands[0][1], 255, 255))
        for h0, h1 in bands[1:]:
            mask |= cv2.inRange(hsv, (h0, c.min_saturation, c.min_value), (h1, 255, 255))
        return mask

    def _blobs(self, rgb: np.ndarray, hsv: np.ndarray, predicted: Pixel | None, limit: int) -> list[PixelDetection]:
        # outside the window is background: the default border would let the closing grow the blob into it
        mask = cv2.morphologyEx(
            self._mask(hsv), cv2.MORPH_CLOSE, _CLOSE_3x3, borderType=cv2.BORDER_CONSTANT, borderValue=0
        )
        _, labels, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
        stats, centroids = stats[1:], centroids[1:]  # label 0 is the background
        blobs, taken = [], np.zeros(len(stats), bool)
        for seed in self._seed_order(stats, centroids, predicted):
            if taken[seed]:
                continue
            ids = self._merged_with(stats, seed)
            taken[ids] = True
            found = self._measure(rgb, hsv, labels, stats, ids)
            if found.found:
                blobs.append(found)
                if len(blobs) == limit:
                    break
        return blobs

    def _seed_order(self, stats: np.ndarray, centroids: np.ndarray, predicted: Pixel | None) -> np.ndarray:
        big_enough = np.flatnonzero(stats[:, cv2.CC_STAT_AREA] >= self.config.min_area)
        if predicted is None:
            key = -stats[big_enough, cv2.CC_STAT_AREA]
        else:
            key = np.hypot(*(centroids[big_enough] - np.asarray(predicted, float)).T)
        return big_enough[np.argsort(key, kind="stable")]

    @staticmethod
    def _merged_with(stats: np.ndarray, seed: int) -> np.ndarray:
        """The seed and the components within half its size of it: pieces of one patterned object."""
        x, y, w, h = stats[:, 0], stats[:, 1], stats[:, 2], stats[:, 3]
        gap_x = np.maximum(0, np.maximum(x, x[seed]) - np.minimum(x + w, x[seed] + w[seed]))
        gap_y = np.maximum(0, np.maximum(y, y[seed]) - np.minimum(y + h, y[seed] + h[seed]))
        merge_gap = max(1.0, 0.5 * max(w[seed], h[seed]))
        return np.flatnonzero(np.maximum(gap_x, gap_y) <= merge_gap)

    def _measure(self, rgb, hsv, labels: np.ndarray, stats: np.ndarray, ids: np.ndarray) -> PixelDetection:
        x0, y0 = int(stats[ids, 0].min()), int(stats[ids, 1].min())
        x1, y1 = int((stats[ids, 0] + stats[ids, 2]).max()), int((stats[ids, 1] + stats[ids, 3]).max())
        bbox = (x0, y0, x1 - x0, y1 - y0)
        # the weights live on the blob's box plus the one-pixel rim that partial coverage may leave unmasked
        rim = np.s_[max(0, y0 - 1) : y1 + 1, max(0, x0 - 1) : x1 + 1]
        member = np.isin(labels[rim], ids + 1).astype(np.uint8)  # stats[i] is label i + 1
        area = int(np.count_nonzero(member))
        weights = self._coverage(rgb[rim], member, max(bbox[2], bbox[3]))
        total = float(weights.sum())
        if total <= 0.0 or area < self.config.min_area:
            return PixelDetection.missing(self.name)
        rows, cols = np.indices(weights.shape)
        u = rim[1].start + float((weights * cols).sum()) / total
        v = rim[0].start + float((weights * rows).sum()) / total
        purity = float(hsv[rim][..., 1][member > 0].mean()) / 255.0
        score = purity * area / (area + self.config.half_score_area)
        if score < self.config.threshold:
            return PixelDetection.missing(self.name, score)
        return PixelDetection(True, u, v, score, self.name, bbox)

    def _coverage(self, region: np.ndarray, member: np.ndarray, size: int) -> np.ndarray:
        """Per-pixel object coverage estimate in [0, 1] (step 3 of the module docstring)."""
        r = math.ceil(max(1.0, 0.5 * size))  # wide enough to fill the pattern's holes
        # pad by the kernel radius: the closing must see the blob as if on an endless empty image
        padded = cv2.copyMakeBorder(member, r, r, r, r, cv2.BORDER_CONSTANT, value=0)
        filled = cv2.morphologyEx(padded, cv2.MORPH_CLOSE, np.ones((2 * r + 1, 2 * r + 1), np.uint8))[r:-r, r:-r]
        interior = cv2.erode(filled, _CLOSE_3x3, borderType=cv2.BORDER_CONSTANT, borderValue=0)
        support = cv2.dilate(filled, _CLOSE_3x3)
        chroma = (region.reshape(-1, 3).astype(np.float32) @ self._chroma_axis).reshape(member.shape)
        inside = np.sort(chroma[member > 0])
        reference = max(float(inside[int(0.9 * (inside.size - 1))]), 1e-6)  # 90th percentile: the lit colour
        soft = np.clip(chroma / reference, 0.0, 1.0)
        return np.where(support > 0, np.maximum(soft, interior), 0.0)
