"""What the Tune tab shows, as plain data: the searchable parameters and their prefilled ranges, the --param text
of a pick, the progress line, the best configurations, a configuration's diff, the objective plots and a replayed
trial's outcome."""

from __future__ import annotations

import math
from decimal import Decimal
from typing import Any

from core.config import Config, ParamSpec, flatten, iter_params
from core.sim.trials import TrialResult, TrialSpec
from core.tune import Metrics, rank_key
from core.tune.space import NOT_TUNABLE

INWARD = 0.01        # an open bound is prefilled this share of the range inside it


def tunable_params(config: Config) -> dict[str, ParamSpec]:
    """{path: spec} of the parameters a study can search: numbers (a range) and booleans or Literals (a list)."""
    out = {}
    for spec in iter_params(config):
        numeric = spec.annotation in (int, float)
        if spec.path not in NOT_TUNABLE and (numeric or spec.annotation is bool or spec.choices):
            out[spec.path] = spec
    return out


def is_range(spec: ParamSpec) -> bool:
    """Whether the parameter is searched as a range (numbers) rather than a list of values."""
    return spec.annotation in (int, float) and not spec.choices


def default_range(spec: ParamSpec) -> tuple[float, float]:
    """(low, high) prefilled for a numeric parameter: its own range, open ends moved inside, unbounded ends
    one |value| (or 1) away from its value."""
    value = float(spec.value)
    width = abs(value) or 1.0
    low = value - width if spec.ge is None else float(spec.ge)
    high = value + width if spec.le is None else float(spec.le)
    step = INWARD * (high - low)
    if spec.annotation is int:
        low, high = math.ceil(low) + (spec.lower_open and low == spec.ge), math.floor(high) - (
            spec.upper_open and high == spec.le)
        return float(low), float(max(high, low + 1))
    return low + step * spec.lower_open, high - step * spec.upper_open


def digits(*values: float) -> int:
    """Decimal digits that show every one of `values` (to 6 significant digits), 0 to 8: a number input's precision."""
    places = [-int(Decimal(f"{v:.6g}").normalize().as_tuple().exponent) for v in values]
    return max(0, min(8, max(places, default=0)))


def default_choices(spec: ParamSpec) -> str:
    """The values prefilled for a list parameter: its Literal's choices, or true,false."""
    if spec.choices:
        return ",".join(str(c) for c in spec.choices)
    return "true,false"


def param_text(path: str, *, low: float, high: float, log: bool, integer: bool) -> str:
    """The --param text of a range, e.g. 'planner.k_nav=0.5:0.9:log'."""
    ends = f"{int(low)}:{int(high)}" if integer else f"{low:g}:{high:g}"
    return f"{path}={ends}" + (":log" if log else "")


def _metrics(row: dict[str, Any]) -> Metrics:
    return Metrics(trials=1, success_rate=row["success_rate"], mud_rate=row["mud_rate"],
                   slope_rate=row["slope_rate"], path_m=row["path_m"])


def best_rows(report: dict[str, Any], count: int = 5) -> list[dict[str, Any]]:
    """The `count` best completed configurations of a report, best first (core/tune's rank_key)."""
    done = [row for row in report["configurations"] if row["success_rate"] is not None]
    return sorted(done, key=lambda row: (rank_key(_metrics(row)), row["number"]))[:count]


def row_label(row: dict[str, Any]) -> str:
    """A configuration in one line: number, success, mud, path."""
    path = "no success" if row["path_m"] is None else f"path {row['path_m']:.1f} m"
    return f"#{row['number']}: success {row['success_rate']:.0%}, mud {row['mud_rate']:.0%}, {path}"


def progress_text(state: str, name: str, done: int, budget: int, best: dict[str, Any] | None,
                  trials_per_min: float) -> str:
    """The progress line: state, configurations done / budget, best so far, sim trials per minute."""
    best_text = "none yet" if best is None else row_label(best)
    return (f"**{state}** `{name}`: {done} / {budget} configurations · best {best_text} · "
            f"{trials_per_min:.1f} trials/min")


def config_diff(config: Config, params: dict[str, Any]) -> list[tuple[str, Any, Any]]:
    """(path, current, new) of each of `params` that differs from `config`."""
    current = flatten(config.model_dump(mode="json"))
    return [(path, current.get(path), value) for path, value in params.items() if current.get(path) != value]


def diff_markdown(config: Config, params: dict[str, Any]) -> str:
    """A configuration's diff against the current config as a markdown table."""
    rows = config_diff(config, params)
    if not rows:
        return "Same as the current config."
    lines = ["| parameter | current | this configuration |", "|---|---|---|"]
    lines += [f"| {path} | {old:g} | {new:g} |" if isinstance(old, float) and isinstance(new, float)
              else f"| {path} | {old} | {new} |" for path, old, new in rows]
    return "\n".join(lines)


def objective_figure(report: dict[str, Any], paths: list[str]) -> Any:
    """A plotly figure: success rate by configuration number (best so far as a line), then success against each of
    the first three searched parameters (named under their plots)."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    rows = [row for row in report["configurations"] if row["success_rate"] is not None]
    rows.sort(key=lambda row: row["number"])
    shown = paths[:3]
    fig = make_subplots(rows=1, cols=1 + len(shown), shared_yaxes=True, horizontal_spacing=0.06)
    numbers = [row["number"] for row in rows]
    success = [row["success_rate"] for row in rows]
    best = [max(success[: i + 1]) for i in range(len(success))]
    fig.add_trace(go.Scatter(x=numbers, y=success, mode="markers", name="success"), row=1, col=1)
    fig.add_trace(go.Scatter(x=numbers, y=best, mode="lines", name="best so far"), row=1, col=1)
    for col, path in enumerate(shown, start=2):
        values = [row["params"].get(path) for row in rows]
        fig.add_trace(go.Scatter(x=values, y=success, mode="markers", name=path, showlegend=False), row=1, col=col)
    for col, title in enumerate(["configuration", *shown], start=1):     # under each plot: titles above collide
        fig.update_xaxes(title_text=title, title_font_size=10, tickfont_size=9, row=1, col=col)
    fig.update_xaxes(dtick=max(1, math.ceil(len(numbers) / 5)), row=1, col=1)    # whole configuration numbers
    fig.update_yaxes(range=[-0.05, 1.05], title_text="success rate", title_font_size=10, tickfont_size=9, row=1,
                     col=1)
    fig.update_layout(margin={"l": 40, "r": 10, "t": 10, "b": 40}, showlegend=False)
    return fig


def trial_label(spec: TrialSpec) -> str:
    """One trial of a configuration in one line: scenario, index and its seed (the simulator's (seed, index))."""
    return f"{spec.scenario} trial {spec.index}: seed ({spec.seed}, {spec.index})"


def _outcome_text(outcome: str, path_m: float, mud: bool, high_slope: bool) -> str:
    return f"{outcome}, path {path_m:.2f} m, mud {'yes' if mud else 'no'}, high slope {'yes' if high_slope else 'no'}"


def replay_text(number: int, label: str, result: TrialResult, measured: dict[str, Any] | None) -> str:
    """What a replayed trial did (outcome after s, path m, mud, slope) beside what the study measured for it."""
    text = (f"**Replayed** #{number}, {label}: " + _outcome_text(result.outcome, result.path_m, result.mud,
                                                                  result.high_slope) + f", {result.time_s:.1f} s")
    if measured is None:
        return text + " (the study kept no outcome of this trial)"
    same = (measured["outcome"], measured["mud"], measured["high_slope"]) == (
        result.outcome, result.mud, result.high_slope) and abs(measured["path_m"] - result.path_m) < 1e-3
    return text + (" (as the study measured)" if same else " (the study measured: " + _outcome_text(
        measured["outcome"], measured["path_m"], measured["mud"], measured["high_slope"]) + ")")
