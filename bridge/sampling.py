"""A scenario's `sweep:` field: which points a sweep runs, and what its table adds.

Two forms. The plain one, dotted paths to lists of one length, zipped (point i takes the i-th
value of each):

    sweep:
      setpoints.omega_in: [0.78, 1.17, 1.56]

The block form, whose blocks combine as a product, in the order written:

    sweep:
      grid:   {controllers.speed.impl: [pid, fuzzy_pid]}      # every combination of the lists
      zip:    {setpoints.omega_in: [1, 2], duration: [8, 4]}  # lists of one length, zipped
      lhs:                                                    # Latin hypercube (scipy.stats.qmc)
        n: 16
        seed: 2016
        ranges:
          plant.G_p: {relative: 0.10}     # the scenario's value (or the FMU's default) +-10 %
          plant.mu_roll: [0.018, 0.022]   # or [low, high]
      random: {n: 16, seed: 1, ranges: {...}}                 # independent uniform samples
      metrics:                            # extra table columns, from the checks' values
        steady_error: {check: 3, minus: v_target}  # minus a setpoint (at the window's end) or a number
      plot: [steady_error]                # the columns `sweep.png` draws against the parameters

Samples are uniform over their ranges and reproducible from the seed. `check_spec` validates the
shape (scenario loading calls it); `points` turns a valid spec into the points.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np

from frobot.bridge.scenario import ScenarioError
from frobot.bridge.scenario_schema import PLANT_PARAMETERS
from frobot.bridge.scenario_schema import SWEEP_BLOCKS as BLOCKS
from frobot.bridge.scenario_schema import SWEEP_REPORT as REPORT
from frobot.bridge.scenario_schema import SWEEP_SAMPLERS as SAMPLERS

MAX_POINTS = 100_000


def _is_number(v: Any) -> TypeGuard[float]:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and bool(np.isfinite(v))


def _lists(block: Any, path: Path | str, where: str, *, same_length: bool) -> dict[str, list[Any]]:
    if not isinstance(block, dict) or not block:
        raise ScenarioError(path, where, f"a mapping of dotted paths to lists of values, got {block!r}")
    for key, values in block.items():
        if not isinstance(key, str) or not key:
            raise ScenarioError(path, where, f"dotted paths as keys, got {key!r}")
        if not isinstance(values, list) or not values:
            raise ScenarioError(path, f"{where}.{key}", f"a non-empty list of values, got {values!r}")
    lengths = sorted({len(v) for v in block.values()})
    if same_length and len(lengths) > 1:
        raise ScenarioError(path, where, f"lists of one length (they are zipped into points), got lengths {lengths}")
    return block


def _samples(block: Any, path: Path | str, where: str) -> dict[str, Any]:
    if not isinstance(block, dict):
        raise ScenarioError(path, where, f"a mapping with n, seed and ranges, got {block!r}")
    extra = sorted(set(block) - {"n", "seed", "ranges"})
    if extra:
        raise ScenarioError(path, f"{where}.{extra[0]}", "a known field (n, seed, ranges)")
    n, seed = block.get("n"), block.get("seed")
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_POINTS:
        raise ScenarioError(path, f"{where}.n", f"a whole number of samples, 1 to {MAX_POINTS}, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(
            path, f"{where}.seed", f"a whole number >= 0 (the samples are reproducible from it), got {seed!r}"
        )
    ranges = block.get("ranges")
    if not isinstance(ranges, dict) or not ranges:
        raise ScenarioError(path, f"{where}.ranges", f"a mapping of dotted paths to ranges, got {ranges!r}")
    for key, r in ranges.items():
        w = f"{where}.ranges.{key}"
        if isinstance(r, dict):
            rel = r.get("relative")
            if set(r) != {"relative"} or not _is_number(rel) or not 0 < rel < 1:
                raise ScenarioError(path, w, f"{{relative: FRACTION}} with 0 < FRACTION < 1, got {r!r}")
        elif not (isinstance(r, list) and len(r) == 2 and all(_is_number(v) for v in r) and r[0] < r[1]):
            raise ScenarioError(path, w, f"[low, high] with low < high, or {{relative: FRACTION}}, got {r!r}")
    return block


def check_spec(spec: Any, path: Path | str) -> dict[str, Any]:
    """The `sweep:` field, validated (ScenarioError naming the field otherwise); {} when absent."""
    if spec is None:
        return {}
    if not isinstance(spec, dict):
        raise ScenarioError(path, "sweep", f"a mapping, got {type(spec).__name__}")
    if not spec:
        return spec
    if not set(spec) & set(BLOCKS + REPORT):
        _lists(spec, path, "sweep", same_length=True)
        return spec
    extra = sorted(set(spec) - set(BLOCKS + REPORT), key=str)
    if extra:
        raise ScenarioError(
            path,
            f"sweep.{extra[0]}",
            f"one of {', '.join(BLOCKS + REPORT)} (or only dotted paths to lists, zipped, without blocks)",
        )
    for name in ("grid", "zip"):
        if name in spec:
            _lists(spec[name], path, f"sweep.{name}", same_length=name == "zip")
    for name in SAMPLERS:
        if name in spec:
            _samples(spec[name], path, f"sweep.{name}")
    metrics = spec.get("metrics", {})
    if not isinstance(metrics, dict):
        raise ScenarioError(path, "sweep.metrics", f"a mapping of column names to {{check, minus}}, got {metrics!r}")
    for name, m in metrics.items():
        w = f"sweep.metrics.{name}"
        if not isinstance(m, dict) or "check" not in m or set(m) - {"check", "minus"}:
            raise ScenarioError(path, w, f"{{check: INDEX, minus: SETPOINT or NUMBER (optional)}}, got {m!r}")
        if isinstance(m["check"], bool) or not isinstance(m["check"], int) or m["check"] < 0:
            raise ScenarioError(path, f"{w}.check", f"the index of a check (0 for the first), got {m['check']!r}")
        if "minus" in m and not (isinstance(m["minus"], str) or _is_number(m["minus"])):
            raise ScenarioError(path, f"{w}.minus", f"a setpoint name or a number, got {m['minus']!r}")
    plot = spec.get("plot", [])
    if not (isinstance(plot, str) or isinstance(plot, list) and all(isinstance(c, str) for c in plot)):
        raise ScenarioError(
            path, "sweep.plot", f"a column of the table, or a list of them ([]: the default plot), got {plot!r}"
        )
    if not set(spec) & set(BLOCKS):
        raise ScenarioError(path, "sweep", f"at least one block of points ({', '.join(BLOCKS)})")
    return spec


def _base_value(data: dict[str, Any], dotted: str, path: Path | str, where: str) -> float:
    """The value a relative range is taken around: the scenario's, else the FMU parameter's default."""
    node: Any = data
    for key in dotted.split("."):
        if isinstance(node, dict) and key in node:
            node = node[key]
        elif isinstance(node, list) and key.isdigit() and int(key) < len(node):
            node = node[int(key)]
        else:
            node = None
            break
    if node is None and dotted.startswith("plant.") and dotted[6:] in PLANT_PARAMETERS:
        node = PLANT_PARAMETERS[dotted[6:]].start
    if not _is_number(node) or node == 0:
        raise ScenarioError(
            path,
            where,
            f"a nonzero number at {dotted} in the scenario to take a relative range "
            f"around (or [low, high]), got {node!r}",
        )
    return float(node)


def _sample(kind: str, block: dict[str, Any], data: dict[str, Any], path: Path | str) -> list[dict[str, float]]:
    from scipy.stats import qmc

    keys = list(block["ranges"])
    lo, hi = [], []
    for key in keys:
        r = block["ranges"][key]
        if isinstance(r, dict):
            base = _base_value(data, key, path, f"sweep.{kind}.ranges.{key}")
            a, b = sorted((base * (1 - r["relative"]), base * (1 + r["relative"])))
        else:
            a, b = r
        lo.append(float(a))
        hi.append(float(b))
    if kind == "lhs":
        unit = qmc.LatinHypercube(d=len(keys), rng=np.random.default_rng(block["seed"])).random(block["n"])
    else:
        unit = np.random.default_rng(block["seed"]).random((block["n"], len(keys)))
    values = qmc.scale(unit, lo, hi)
    return [{k: float(v) for k, v in zip(keys, row)} for row in values]


def points(spec: dict[str, Any], data: dict[str, Any], path: Path | str) -> list[dict[str, Any]]:
    """The points of a valid spec, each {dotted path: value}; `data` is the raw scenario (after
    overrides), which relative ranges are taken around."""
    if not set(spec) & set(BLOCKS + REPORT):
        n = len(next(iter(spec.values())))
        return [{k: v[i] for k, v in spec.items()} for i in range(n)]
    axes: list[list[dict[str, Any]]] = []
    for name, block in spec.items():
        if name == "grid":
            axes.append(
                [dict(combo) for combo in itertools.product(*[[(k, v) for v in vs] for k, vs in block.items()])]
            )
        elif name == "zip":
            n = len(next(iter(block.values())))
            axes.append([{k: v[i] for k, v in block.items()} for i in range(n)])
        elif name in SAMPLERS:
            axes.append(_sample(name, block, data, path))
    total = int(np.prod([len(a) for a in axes]))
    if total > MAX_POINTS:
        raise ScenarioError(path, "sweep", f"at most {MAX_POINTS} points, got {total}")
    out = []
    for combo in itertools.product(*axes):
        point: dict[str, Any] = {}
        for part in combo:
            point.update(part)
        out.append(point)
    return out


def check_report(
    spec: dict[str, Any], *, checks: int, setpoints: list[str], columns: list[str], path: Path | str
) -> None:
    """The spec's `metrics` and `plot` against the scenario: checks that exist, setpoints it has,
    a column the table will have (`columns`: the ones it has without the spec's metrics)."""
    metrics = spec.get("metrics", {})
    for name, m in metrics.items():
        if m["check"] >= checks:
            raise ScenarioError(path, f"sweep.metrics.{name}.check", f"the index of a check, below {checks}")
        if isinstance(m.get("minus"), str) and m["minus"] not in setpoints:
            raise ScenarioError(
                path, f"sweep.metrics.{name}.minus", f"a setpoint ({', '.join(setpoints)}), got {m['minus']!r}"
            )
        if name in columns:
            raise ScenarioError(path, f"sweep.metrics.{name}", "a name that is not already a column of the table")
    for column in plot_columns(spec):
        if column not in list(columns) + list(metrics):
            raise ScenarioError(
                path,
                "sweep.plot",
                f"a column of the table ({', '.join(list(columns) + list(metrics))}), got {column!r}",
            )


def plot_columns(spec: dict[str, Any]) -> list[str]:
    """The columns `sweep.png` draws against the parameters ([]: the default plot)."""
    plot = spec.get("plot", [])
    return [plot] if isinstance(plot, str) else list(plot)


def metric_columns(
    spec: dict[str, Any], checks: list[dict[str, Any]], setpoints: dict[str, list[tuple[float, float]]]
) -> dict[str, float | None]:
    """The spec's `metrics` for one point (checked by check_report): a check's value, minus a
    setpoint (its value at the end of the check's window) or a number; None where the check has
    no single value."""
    out: dict[str, float | None] = {}
    for name, m in spec.get("metrics", {}).items():
        c = checks[m["check"]]
        minus = m.get("minus", 0.0)
        if isinstance(minus, str):
            minus = [v for t, v in setpoints[minus] if t <= c["window"][1]][-1]
        out[name] = float(c["value"] - minus) if _is_number(c["value"]) else None
    return out
