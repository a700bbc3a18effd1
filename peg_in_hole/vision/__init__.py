"""Perception of the search stage: the two camera views, auto-labelled data, the U-Net."""

from peg_in_hole.vision.render import BACKGROUND, CLASSES, HOLE, PEG, SegmentedCameras, geom_classes

__all__ = ["BACKGROUND", "CLASSES", "HOLE", "PEG", "SegmentedCameras", "geom_classes"]
