"""Steering role: the linear CCD (TSL1401) -> front rudder angle, following a line on the floor.

Line position: the pixels are a dark line on a bright floor. A frame whose contrast (max - min)
is below `min_contrast` shows no line. Otherwise pixels darker than the midpoint between the
floor (max) and the darkest pixel form runs; the run nearest the line's last position is taken
(at the figure-8's crossing two lines are in view: keep following the one we were on), and the
line's position is the darkness-weighted centroid of that run, as a lateral offset in metres
(left positive) at the CCD's look-ahead.

A frame that is dark all along (a line lying along the row: at the figure-8's crossing the other
branch runs across the view) is not a lost line: the rudder is held until the line is single
again. Line lost (a bright frame): hold the last rudder for `lost_hold` s, then turn at
`search_rudder` toward the side the line was last seen on until it is back. The `line_lost`
output (0 or 1) says which.

Implementations:
- `ccd_pd`: PD on the lateral offset -> rudder, with angle and rate limits (the servo).
- `pure_pursuit`: steer so that the *front wheel's* circle passes through the line point seen
  at the look-ahead (D from the leg wheels, offset y): with wheelbase L the rear turns about
  (0, R), R = (D^2 + y^2 - L^2) / (2 y), so rudder = atan(2 y L / (D^2 - L^2 + y^2)). The usual
  pure pursuit puts the leg wheels on that circle; the front wheel then runs wide of tight
  curves and, with a CCD 0.74 m ahead, the line leaves the view.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from collections.abc import Sequence
from typing import Any

from frobot.controllers.sdk import PLANT_PARAM, Controller, Param, register
from frobot.plant.variables import CCD_PIXELS


def pixel_width(plant: dict[str, float]) -> float:
    """Floor width one pixel sees at the look-ahead, m: the row is 2 (h / sin tilt) tan(fov / 2)
    wide (plant/src/ccd.c); 4.0 mm at the plant's defaults (a wide-angle lens)."""
    return 2 * (plant["ccd_height"] / math.sin(plant["ccd_tilt"])) * math.tan(0.5 * plant["ccd_fov"]) / CCD_PIXELS


def lookahead(plant: dict[str, float]) -> float:
    """The CCD's view point ahead of the leg wheels, m: wheelbase, the mount ahead of the front
    wheel, and h / tan(tilt) ahead of the lens (0.74 m at the plant's defaults)."""
    return plant["wheelbase"] + (plant["ccd_offset"] + plant["ccd_height"] / math.tan(plant["ccd_tilt"]))


# What the line follower knows of the robot (the CCD's geometry, the wheelbase, the rudder's
# lock) comes from its `plant` parameter over plant/variables.py's defaults: a scenario that moves
# the CCD says whether the controller knows it by giving it the same values, or not.
COMMON: dict[str, Any] = {
    "plant": PLANT_PARAM,
    "pixel_width": Param(
        model=pixel_width,
        positive=True,
        unit="m",
        doc="floor width per pixel at the look-ahead; default from the plant's CCD geometry",
    ),
    "min_contrast": Param(0.2, min=0.0, max=1.0, doc="intensity: below this there is no line in view"),
    "rudder_max": Param(
        model=lambda m: m["rudder_max"],
        positive=True,
        max=1.5,
        unit="rad",
        doc="servo angle limit; default the plant's full lock rudder_max",
    ),
    "rudder_rate": Param(6.0, positive=True, unit="rad/s", doc="servo rate limit"),
    "lost_hold": Param(0.3, min=0.0, unit="s", doc="hold the rudder this long after the line is lost"),
    "search_rudder": Param(0.5, min=0.0, max=1.5, unit="rad", doc="then turn at this angle toward where it was"),
}


def line_offset(
    pixels: Sequence[float], previous: float | None, pixel_width: float, min_contrast: float
) -> float | None:
    """Lateral offset of the line at the look-ahead, m (left positive), or None when none is seen."""
    return _find_line(_floats(pixels), previous, pixel_width, min_contrast)[0]


def _floats(pixels: Sequence[float]) -> list[float]:
    return pixels.tolist() if hasattr(pixels, "tolist") else [float(v) for v in pixels]


def _find_line(
    px: Sequence[float], previous: float | None, pixel_width: float, min_contrast: float
) -> tuple[float | None, float]:
    """(line_offset, the brightest pixel). Plain Python: for 128 pixels numpy's per-call cost is
    more than the work (this runs 100 times a simulated second)."""
    hi, lo = max(px), min(px)
    if hi - lo < min_contrast:
        return None, hi
    mid = 0.5 * (hi + lo)
    dark = [j for j, v in enumerate(px) if v < mid]
    n, end = len(px), len(dark)
    centre = 0.5 * (n - 1)
    best, best_distance = None, math.inf
    k = 0
    while k < end:  # each run of consecutive dark pixels
        start = dark[k]
        while k + 1 < end and dark[k + 1] == dark[k] + 1:
            k += 1
        stop = dark[k] + 1
        k += 1
        # widen the run by a pixel each side: its partly covered edge pixels carry position too;
        # the weight is the darkness below the brightest pixel
        w_sum = wj_sum = 0.0
        for j in range(max(0, start - 1), min(n, stop + 1)):
            w = hi - px[j]
            w_sum += w
            wj_sum += j * w
        offset = (centre - wj_sum / w_sum) * pixel_width
        # first sight: the line nearest the middle; then the one nearest where it was
        distance = abs(offset) if previous is None else abs(offset - previous)
        if distance < best_distance:
            best, best_distance = offset, distance
    return best, hi


class _LineFollower(Controller):
    def __init__(self, period: float, **params: Any):
        super().__init__(period, **params)
        self.reset()

    def reset(self) -> None:
        self.floor: float | None = None  # the floor's brightness, from frames with a line
        self.offset: float | None = None  # last seen
        self.last_offset: float | None = None
        self.rudder = 0.0
        self.lost_for = 0.0

    @abstractmethod
    def law(self, offset: float, rate: float, speed: float) -> float:
        """Rudder angle (rad) for the line's offset (m, left positive), its rate (m/s), the speed."""

    def step(self, t: float, inputs: dict[str, Any]) -> dict[str, float]:
        rudder, lost = self._step(_floats(inputs["ccd"]), inputs["encoder_v"])
        return {"rudder": rudder, "line_lost": lost}

    def step_vector(self, t: float, x: Sequence[float]) -> tuple[float, float]:
        """(ccd_0 .. ccd_127, encoder_v) -> (rudder, line_lost)."""
        return self._step(x[:CCD_PIXELS], x[CCD_PIXELS])

    def _step(self, pixels: Sequence[float], encoder_v: float) -> tuple[float, float]:
        p, dt = self.p, self.period
        seen, brightest = _find_line(pixels, self.offset, p["pixel_width"], p["min_contrast"])
        if seen is None and self.floor is not None and brightest < self.floor - p["min_contrast"]:
            # dark all along: a crossing line fills the view; hold the rudder, the line is there
            self.last_offset = None
            return self.rudder, 0.0
        if seen is not None:
            self.floor = brightest
        if seen is None:
            self.lost_for += dt
            if self.lost_for <= p["lost_hold"] or self.offset is None:
                target = self.rudder
            else:  # search toward where the line was last seen
                target = math.copysign(p["search_rudder"], self.offset)
            lost = 1.0
        else:
            rate = 0.0 if self.last_offset is None or self.lost_for > 0 else (seen - self.last_offset) / dt
            self.lost_for = 0.0
            self.offset = self.last_offset = seen
            target = self.law(seen, rate, encoder_v)
            lost = 0.0
        step = p["rudder_rate"] * dt
        self.rudder = min(max(target, self.rudder - step, -p["rudder_max"]), self.rudder + step, p["rudder_max"])
        return self.rudder, lost


@register("steering", "ccd_pd")
class CcdPd(_LineFollower):
    """PD on the line's lateral offset at the look-ahead."""

    # kp: with the look-ahead 0.74 m ahead of the leg wheels, a stiffer loop keeps the view point
    # on the line and makes the front wheel cut inside the curves; 3 rad/m keeps it within 6 cm
    params = {
        **COMMON,
        "kp": Param(3.0, min=0.0, unit="rad/m", doc="rudder per metre of line offset"),
        "kd": Param(0.4, min=0.0, unit="rad.s/m", doc="rudder per m/s of the offset's rate"),
    }

    def law(self, offset: float, rate: float, speed: float) -> float:
        return self.p["kp"] * offset + self.p["kd"] * rate


@register("steering", "pure_pursuit")
class PurePursuit(_LineFollower):
    """Steers the front wheel's circle through the line point at the look-ahead."""

    params = {
        **COMMON,
        "lookahead": Param(
            model=lookahead,
            positive=True,
            unit="m",
            doc="the view point ahead of the leg wheels; default from the plant's geometry",
        ),
        "wheelbase": Param(
            model=lambda m: m["wheelbase"],
            positive=True,
            unit="m",
            doc="front wheel to the leg wheels; default the plant's",
        ),
    }

    def law(self, offset: float, rate: float, speed: float) -> float:
        D, L = self.p["lookahead"], self.p["wheelbase"]
        return math.atan2(2.0 * offset * L, D * D - L * L + offset * offset)
