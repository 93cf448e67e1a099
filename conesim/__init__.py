"""conesim: a simulation-first closed-loop testbed for LiDAR + camera cone detection."""

__version__ = "0.1.0"
