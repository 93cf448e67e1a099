"""conesim: a simulation-first closed-loop testbed for LiDAR + camera cone detection.

Importing ``conesim`` (or any of its message, stack or simulator modules) imports neither
Gymnasium nor torch: ``import conesim.envs`` registers the Gymnasium environments.
"""

__version__ = "0.1.0"
