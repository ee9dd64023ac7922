"""stereotrack's photogrammetry package: cameras, calibration, triangulation, bundle adjustment, pipeline."""

__version__ = "0.1.0"
