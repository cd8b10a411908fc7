"""
Moving-object extraction (papers' section 2.1): range image, ground, clusters, classes.

Pure numpy/scipy. Entry point: ``Extractor(ExtractionConfig()).process(points, stamp_ns,
sensor_pose=None) -> ExtractionResult``.
"""

from ros_cw_safety.extraction.config import ExtractionConfig
from ros_cw_safety.extraction.pipeline import STAGES, ExtractionResult, Extractor

__all__ = ['STAGES', 'ExtractionConfig', 'ExtractionResult', 'Extractor']
