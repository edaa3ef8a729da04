"""The detectors by name: ``make_detector(name, **cfg)``.

``"blocks"`` is the paper's representative-block matcher (``representative_blocks``), ``"colour"`` the HSV
blob detector (``colour_blob``). Both implement ``detect(image, predicted) -> PixelDetection``. ``cfg`` holds
fields of the detector's config dataclass; for ``"blocks"`` a ``colour`` mapping configures its colour
bootstrap (or ``colour=None`` disables it).
"""

from __future__ import annotations

import dataclasses

from .colour_blob import ColourBlobConfig, ColourBlobDetector
from .detection import Detector, PixelDetection
from .representative_blocks import BlockConfig, RepresentativeBlockDetector

__all__ = [
    "DETECTORS",
    "BlockConfig",
    "ColourBlobConfig",
    "ColourBlobDetector",
    "Detector",
    "PixelDetection",
    "RepresentativeBlockDetector",
    "make_detector",
]


def _config(cls, name: str, cfg: dict):
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(cfg) - known)
    if unknown:
        raise ValueError(f"detector {name!r}: unknown option(s) {unknown}; known: {sorted(known)}")
    return cls(**cfg)


def _colour(**cfg) -> ColourBlobDetector:
    return ColourBlobDetector(_config(ColourBlobConfig, "colour", cfg))


def _blocks(**cfg) -> RepresentativeBlockDetector:
    if isinstance(cfg.get("colour"), dict):
        cfg["colour"] = _config(ColourBlobConfig, "blocks.colour", cfg["colour"])
    return RepresentativeBlockDetector(_config(BlockConfig, "blocks", cfg))


DETECTORS = {"blocks": _blocks, "colour": _colour}


def make_detector(name: str, **cfg) -> Detector:
    """A new detector by name (``"blocks"`` or ``"colour"``) with config fields ``cfg``."""
    try:
        factory = DETECTORS[name]
    except KeyError:
        raise ValueError(f"unknown detector {name!r}; choose one of {sorted(DETECTORS)}") from None
    return factory(**cfg)
