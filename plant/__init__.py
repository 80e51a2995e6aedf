"""The FroBot plant: C model source, FMI descriptions and the build of the FMUs."""

from frobot.plant.build import ensure_fmus, build_fmus  # noqa: F401
