"""The FroBot plant: C model source, FMI descriptions and the build of the FMUs."""

from frobot.plant.build import build_fmus, ensure_fmus

__all__ = ["build_fmus", "ensure_fmus"]
