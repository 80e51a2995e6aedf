"""A controller with a bug, from outside the package, for the tests: the built-in ROLE / BASE
implementation until t >= AT s, then BUG: `raise` (it raises RuntimeError), `garbled` (it raises
one whose message has a lone surrogate and an ANSI escape), `count` (its step_vector returns one
value too few), `huge` (its first value an int no float holds), `dict_string` (through its dict
step, its first output a str), `ndarray` (it returns its values as a numpy array: no bug),
`slow` (it takes 0.2 s once, then is itself again), `reset` (its reset raises: it cannot start),
`token_first` (it raises as `raise` does, and its host drops its liveliness tokens 0.05 s before it
puts the ERROR: the order the network may give them) or `none` (no bug: the positive control). Run as
`python buggy_controller.py ROLE BASE BUG AT RUN_ID ENDPOINT`; it serves like `frobot controller`
(its output, traceback included, on stderr)."""

from __future__ import annotations

import sys
import time

import numpy as np

from frobot.controllers import Controller, register
from frobot.controllers.host import serve
from frobot.controllers.net import config
from frobot.controllers.roles import ROLES
from frobot.controllers.sdk import implementation

role, base, bug, at, run_id, endpoint = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4]), *sys.argv[5:7]


@register(role, "buggy")
class Buggy(implementation(role, base)):  # type: ignore[misc, valid-type]
    def reset(self):
        if bug == "reset":
            raise RuntimeError("no calibration file")
        super().reset()

    def step_vector(self, t, x):
        y = super().step_vector(t, x)
        if t >= at and bug in ("raise", "token_first"):
            raise RuntimeError(f"a bug at t = {t:g} s")
        if t >= at and bug == "garbled":
            raise RuntimeError("\udcff \x1b[31mred")
        if t >= at and bug == "ndarray":
            return np.asarray(y)
        if t >= at and bug == "huge":
            return (10**400, *y[1:])
        if t >= at and bug == "count":
            return y[:-1]
        if t >= at and bug == "slow" and not self.__dict__.get("was_slow"):
            self.was_slow = True
            time.sleep(0.2)
        return y


if bug.startswith("dict_"):  # through the dict step (no fast path), its outputs wrong from AT on

    @register(role, "buggy")
    class DictBuggy(implementation(role, base)):  # type: ignore[misc, valid-type, no-redef]
        step_vector = Controller.step_vector  # (the SDK's own: the host takes the dict step)

        def step(self, t, inputs):
            spec = ROLES[role]
            y = implementation(role, base).step_vector(self, t, [inputs[n] for n in spec.input_names])
            out = dict(zip(spec.output_names, y))
            if t >= at and bug == "dict_string":
                out[spec.output_names[0]] = str(y[0])
            return out


if bug == "token_first":  # the host's tokens kept where its last word can drop them first
    from contextlib import contextmanager

    from frobot.controllers import host

    tokens: list = []

    class _Token:
        def __init__(self, token):
            self.token = token

        def undeclare(self):
            if self.token is not None:
                self.token, token = None, self.token
                token.undeclare()

    class _Liveliness:
        def __init__(self, liveliness):
            self.liveliness = liveliness

        def __getattr__(self, name):
            return getattr(self.liveliness, name)

        def declare_token(self, key):
            tokens.append(_Token(self.liveliness.declare_token(key)))
            return tokens[-1]

    class _Session:
        def __init__(self, session):
            self.session = session

        def __getattr__(self, name):
            return getattr(self.session, name)

        def liveliness(self):
            return _Liveliness(self.session.liveliness())

    opened, said = host.open_session, host._last_word

    @contextmanager
    def open_session(cfg):
        with opened(cfg) as session:
            yield _Session(session)

    def tokens_first(session, key, report):
        for token in tokens:
            token.undeclare()
        time.sleep(0.05)  # (the bridge waits 0.2 s for it: room for a loaded machine)
        said(session.session if isinstance(session, _Session) else session, key, report)

    host.open_session, host._last_word = open_session, tokens_first


sys.exit(serve(role, "buggy", run_id=run_id, zenoh_config=config(connect=[endpoint])))
