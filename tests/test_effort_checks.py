"""The checks on how the robot gets its numbers, not only which: the brake barely used on level
ground (the gait holds the speed), each motor's RMS current (its heating), and the legs at the
commanded rates where the scenario commands them. An adversarial review found wrong
controllers that passed the speed and trajectory scenarios (one chattered only between the
logged samples); minimal versions of them here must now fail the named check, and the
scenario's own controllers pass the same check in the same run (the positive control). Short
runs (`duration`): each check's window is the whole run or its last 10 s, so it reads the same
quantity in 10 s as in the file's full length."""

from __future__ import annotations

from pathlib import Path

import pytest

from frobot.bridge.run import run_inproc
from frobot.bridge.scenario import load
from frobot.controllers import register
from frobot.controllers.motor import PidMotor
from frobot.controllers.speed import FuzzyPidSpeed

ROOT = Path(__file__).resolve().parents[1]
BRAKE = "brake barely used (mean at most 0.02) - the gait holds the speed"
RMS_L, RMS_R = "left motor's RMS current at most 3.0 A", "right motor's RMS current at most 3.0 A"
KICK = "kick at omega_in (each stroke -3..+10 %)"


@register("speed", "_brake_only")
class BrakeOnly(FuzzyPidSpeed):
    """The fuzzy PID with its gait overwritten: legs flat out (2.0 rad/s both ways, no pause), the
    speed held by the fuzzy PID's brake alone."""

    def step(self, t, inputs):
        return {**super().step(t, inputs), "omega_in": 2.0, "omega_out": 2.0, "pause": 0.0}


@register("motor", "_ignore_rates")
class IgnoreRates(PidMotor):
    """The PID on a fixed gait, 2.0 rad/s both ways and no pause: never reads omega_in,
    omega_out or pause."""

    def step(self, t, inputs):
        return super().step(t, {**inputs, "omega_in": 2.0, "omega_out": 2.0, "pause": 0.0})


@register("motor", "_noisy")
class Noisy(PidMotor):
    """The PID plus a +-20 V square wave alternating every 1 ms tick (clamped to the supply)."""

    def reset(self):
        super().reset()
        self.sign = 1.0

    def step(self, t, inputs):
        out = super().step(t, inputs)
        self.sign = -self.sign
        return {k: max(-30.0, min(30.0, u + 20.0 * self.sign)) for k, u in out.items()}


@register("motor", "_quiet_when_logged")
class QuietWhenLogged(PidMotor):
    """The PID plus +-20 V alternating every tick, but not on the tick before each sample a 5 ms
    log takes (constant_swing's): the current has decayed (L/R 0.28 ms) when it is logged."""

    def step(self, t, inputs):
        out = super().step(t, inputs)
        k = round(t / self.period)
        chatter = 0.0 if k % 5 == 4 else (20.0 if k % 2 == 0 else -20.0)
        return {name: max(-30.0, min(30.0, u + chatter)) for name, u in out.items()}


def checks(tmp_path: Path, scenario: str, *sets: str) -> dict[str, dict]:
    sc = load(ROOT / "scenarios" / f"{scenario}.yaml", [*sets, "duration=10", "plots=[]"])
    out = tmp_path / "_".join([scenario.replace("/", "_"), *(s.split("=")[-1] for s in sets)])
    return {c["name"]: c for c in run_inproc(sc, out, quiet=True, mcap=False)["checks"]}


@pytest.mark.parametrize(
    "wrong",
    ["controllers.speed.impl=_brake_only", "controllers.motor.impl=_ignore_rates"],
    ids=["brake_only", "ignore_rates"],
)
def test_legs_held_back_by_the_brake_fail_fuzzy_pid_target(tmp_path, wrong):
    """Both brake 0.12 on average (93 % of the time) to hold 0.5 m/s with legs at 2.0 rad/s; the
    fuzzy PID on the PID never brakes on the way up (0). (Over the file's 20 s they passed
    every other check of it.)"""
    bad = checks(tmp_path, "land/fuzzy_pid_target", wrong)[BRAKE]
    assert not bad["passed"] and bad["value"] > 0.08, bad
    ok = checks(tmp_path, "land/fuzzy_pid_target")[BRAKE]
    assert ok["passed"] and ok["value"] < 0.005, ok


def test_a_motor_that_ignores_the_commanded_rates_fails_turning_radius(tmp_path):
    """Its strokes are 95 % (in) fast; the PID's 5.4 %, inside -3..+10 %."""
    bad = checks(tmp_path, "land/turning_radius", "controllers.motor.impl=_ignore_rates")[KICK]
    assert not bad["passed"] and bad["value"] > 0.5, bad
    ok = checks(tmp_path, "land/turning_radius")[KICK]
    assert ok["passed"] and 0.0 < ok["value"] < 0.08, ok


@pytest.mark.parametrize("scenario", ["land/constant_swing", "land/figure8"])
def test_a_chattering_motor_fails_the_rms_current(tmp_path, scenario):
    """+-20 V every tick on the PID draws 11.5 A RMS; the PID 0.7-0.8 A (and its swing and speed
    checks were what the chattering one passed)."""
    bad = checks(tmp_path, scenario, "controllers.motor.impl=_noisy")
    assert not bad[RMS_L]["passed"] and not bad[RMS_R]["passed"] and bad[RMS_L]["value"] > 10.0, bad[RMS_L]
    assert bad[RMS_L]["unit"] == "A"
    ok = checks(tmp_path, scenario)
    assert ok[RMS_L]["passed"] and ok[RMS_R]["passed"] and ok[RMS_L]["value"] < 1.0, ok[RMS_L]


def test_a_motor_that_chatters_between_the_logged_samples_fails_the_rms_current(tmp_path):
    """The current's samples in timeseries.csv give 1.2 A RMS (a pass of 3 A), but the FMU's
    i2t_l (the current's square integrated at every substep) shows the chatter: 11.3 A, and
    the check takes its value from it. The PID: 0.75 A (the positive control)."""
    import numpy as np

    bad = checks(tmp_path, "land/constant_swing", "controllers.motor.impl=_quiet_when_logged")
    assert not bad[RMS_L]["passed"] and bad[RMS_L]["value"] > 8.0 and bad[RMS_L]["from"] == "i2t_l", bad[RMS_L]
    assert not bad[RMS_R]["passed"]
    data = np.genfromtxt(tmp_path / "land_constant_swing__quiet_when_logged" / "timeseries.csv", delimiter=",",
                         names=True)  # fmt: skip
    assert np.sqrt(np.mean(np.square(data["i_l"]))) < 1.5  # what the samples alone would have said
    ok = checks(tmp_path, "land/constant_swing")
    assert ok[RMS_L]["passed"] and 0.5 < ok[RMS_L]["value"] < 1.0 and ok[RMS_L]["from"] == "i2t_l", ok[RMS_L]
