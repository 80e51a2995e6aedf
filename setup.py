"""The C codec (controllers/_codec.c) as an optional extension: where it cannot be built (no
compiler or Python headers), the package installs without it and uses the struct code."""

from setuptools import Extension, setup

setup(ext_modules=[Extension("frobot.controllers._codec", ["controllers/_codec.c"], optional=True)])
