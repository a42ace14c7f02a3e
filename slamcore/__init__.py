"""slamcore: neural implicit RGB-D SLAM after Co-SLAM, with configurable decoders."""

__version__ = "0.1.0"
