"""Constants of the track that the master and the physics of the asphalt share."""

SLEEPER_SPACING = 0.65
"""Sleeper spacing d [m] (the paper, section 6)."""
