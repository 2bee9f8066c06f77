"""Asphalt physics (no FMI): master curves of the mixes and the derived sub-ballast parameters."""
