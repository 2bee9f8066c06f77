"""Constants of the track that the FMU, the master and the physics of the asphalt share."""

SLEEPER_SPACING = 0.65
"""Sleeper spacing d [m] (the paper, section 6)."""

LAYER_KEYS = ("rail", "sleeper", "ballast", "layer3")
"""The four track levels, top down, as they name the probe and envelope outputs
(``probe.<level>.displacement``, docs/interface.md); ``layer3`` is the asphalt beam or the
lumped layer."""
