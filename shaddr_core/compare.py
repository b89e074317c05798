"""Paired differences between two evaluated methods, output by output (``shaddr-core compare``).

Two models scored on the same test shapes in the same styles (``evaluate --out``) give two
figures per output, one output being a (test shape, style) pair. The mean of their
differences, with its standard error over the outputs, says whether a change moved a metric by
more than the outputs' own spread, which two means side by side cannot: most of the spread
between outputs is the shapes', and it cancels in the differences.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from shaddr_core.errors import ShaddrError, VoxelFileError
from shaddr_core.evaluate import METHODS, METRICS, load_result
from shaddr_core.surface import LEVEL

Key = tuple[int, str]
"""An output: (test shape's content index, style name)."""


@dataclass(frozen=True)
class Side:
    """One method of one saved result: what ``compare`` pairs."""

    label: str
    """``FILE:METHOD`` as given (or with the default method added)."""
    rows: dict[Key, dict]
    """The method's outputs by (content, style)."""
    settings: dict
    """How the result was scored: ``evaluate``'s "settings" and its content folder."""


@dataclass(frozen=True)
class Paired:
    """One metric's paired differences, other minus base, over the outputs both have."""

    metric: str
    outputs: int
    base: float
    """Mean of the base method over the paired outputs."""
    other: float
    diff: float
    """Mean of other - base."""
    stderr: float
    """Standard error of ``diff`` (NaN for one output)."""
    higher: int
    """Outputs where other is above base."""
    lower: int


def parse_side(spec: str) -> tuple[Path, str]:
    """``FILE[:METHOD]`` -> (file, method); the method defaults to ``model``. Only a known
    method name after the last colon counts as one, so a path may hold colons."""
    path, _, method = spec.rpartition(":")
    if path and method in METHODS:
        return Path(path), method
    return Path(spec), "model"


def load_side(spec: str, category: str) -> Side:
    """The outputs of one method of a result that ``evaluate --out`` wrote."""
    path, method = parse_side(spec)
    result = load_result(path, category)
    rows = [r for r in result["outputs"] if isinstance(r, dict) and r.get("method") == method]
    if not rows:
        present = sorted({str(r["method"]) for r in result["outputs"]
                          if isinstance(r, dict) and r.get("method") is not None})
        raise VoxelFileError(path, f"no outputs of method {method!r} (it has "
                                   f"{', '.join(present) or 'none'})")
    try:
        keyed = {(int(r["content"]), str(r["style"])): r for r in rows}
    except (KeyError, TypeError, ValueError) as exc:
        raise VoxelFileError(path, f"an output without its content and style ({exc!r})") from None
    # results before the levels were settings read the models at one level; where the
    # content came from decides which shapes the indices are
    settings = {"level": LEVEL, "carve_level": LEVEL, **result.get("settings", {}),
                "content": result.get("content")}
    return Side(f"{path}:{method}", keyed, settings)


def _number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def paired_differences(base: Side, other: Side, metrics: tuple[str, ...] = METRICS
                       ) -> list[Paired]:
    """Other minus base for each of ``metrics`` that both sides report as numbers, over the
    outputs both have; ShaddrError when they share no output."""
    keys = sorted(base.rows.keys() & other.rows.keys())
    if not keys:
        raise ShaddrError(f"{base.label} and {other.label} share no output (test shape and "
                          "style): were they evaluated on the same shapes?")
    pairs = []
    for metric in metrics:
        values = [(base.rows[k].get(metric), other.rows[k].get(metric)) for k in keys]
        if not all(_number(a) and _number(b) for a, b in values):
            continue
        a, b = np.array(values, np.float64).T
        for side, column in ((base, a), (other, b)):
            bad = np.flatnonzero(~np.isfinite(column))
            if len(bad):
                raise ShaddrError(f"{side.label}: output {keys[bad[0]]} has {metric} "
                                  f"{column[bad[0]]}, not a finite number")
        d = b - a
        stderr = float(d.std(ddof=1) / math.sqrt(len(d))) if len(d) > 1 else math.nan
        pairs.append(Paired(metric, len(d), float(a.mean()), float(b.mean()), float(d.mean()),
                            stderr, int(np.count_nonzero(d > 0)), int(np.count_nonzero(d < 0))))
    return pairs


def unpaired(base: Side, other: Side) -> tuple[int, int]:
    """Outputs only the base has, and only the other has (left out of the differences)."""
    return len(base.rows.keys() - other.rows.keys()), len(other.rows.keys() - base.rows.keys())


def setting_changes(base: Side, other: Side) -> dict[str, list]:
    """The scoring settings that differ between the two results: {name: [base, other]}. A
    change of patch sample or seed adds sampling noise to the differences."""
    names = sorted(base.settings.keys() | other.settings.keys())
    return {n: [base.settings.get(n), other.settings.get(n)] for n in names
            if base.settings.get(n) != other.settings.get(n)}


def format_paired(pairs: list[Paired], base: Side, other: Side) -> str:
    """The differences as a plain-text table, one row per metric."""
    only_base, only_other = unpaired(base, other)
    n = len(base.rows.keys() & other.rows.keys())
    lines = [f"{other.label} minus {base.label}, paired over {n} outputs (test shape x style)"]
    if only_base or only_other:
        lines.append(f"left out: {only_base} outputs only in {base.label}, {only_other} only "
                     f"in {other.label}")
    changes = setting_changes(base, other)
    if changes:
        lines.append("settings differ: " + ", ".join(f"{k} {a} -> {b}"
                                                     for k, (a, b) in changes.items()))
    width = max([len(p.metric) for p in pairs] + [6])
    lines.append(f"{'metric':<{width}} {'base':>7} {'other':>7} {'diff':>8} {'stderr':>7} "
                 f"{'higher':>6} {'lower':>6}")
    for p in pairs:
        se = "-" if math.isnan(p.stderr) else f"{p.stderr:.4f}"
        lines.append(f"{p.metric:<{width}} {p.base:7.3f} {p.other:7.3f} {p.diff:+8.4f} "
                     f"{se:>7} {p.higher:6d} {p.lower:6d}")
    return "\n".join(lines)


def paired_json(pairs: list[Paired], base: Side, other: Side) -> dict:
    """The differences as a JSON-ready dict (NaN standard errors as None)."""
    only_base, only_other = unpaired(base, other)
    return {"base": base.label, "other": other.label,
            "left_out": {"base_only": only_base, "other_only": only_other},
            "settings_differ": setting_changes(base, other),
            "metrics": {p.metric: {k: (None if isinstance(v, float) and math.isnan(v) else v)
                                   for k, v in asdict(p).items() if k != "metric"}
                        for p in pairs}}
