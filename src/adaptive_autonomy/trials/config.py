"""The study's configuration: every parameter in one TOML file."""

from __future__ import annotations

import math
import sys
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from ..config import InferenceConfig
from ..errors import ConfigError, DataFormatError
from ..operators import operator_kinds
from ..operators.latency import LatencyModel, LinkFaults
from ..operators.population import population
from ..pipeline import Mode
from ..textfiles import read_text

#: The study's default mix of operator kinds: every kind but ``goal_first``, which came
#: after the population was fitted to the thesis's subjects (docs/study.md).
DEFAULT_OPERATORS = ("standard", "closed_loop", "glance", "moving_away", "work_gaze")

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib


@dataclass(frozen=True)
class StudyConfig:
    """Parameters of a simulated study (the thesis's defaults: 6 subjects x 20 trials).

    Attributes:
        seed: Seeds everything: subjects, conditions, cups, noise, latency.
        subjects: Number of simulated subjects.
        trials: Trials per subject.
        modes: The robot modes drawn per trial: the thesis's "D" and "I", and the shared
            mode "S".
        distractor_probability: Chance that a trial has the bell and the distractor.
        time_limit_s: A trial ends at success or after this long, [s].
        alpha_threshold: The bell-to-detection time is until alpha first drops below this.
        bell_range_s: The bell rings at a uniform time in this range, [s].
        distractor_azimuth_deg: Where the distractor appears around the operator: its
            bearing from the head, counted from the direction of the table (+x) toward
            the operator's left (+y), is drawn uniformly from this range, [deg]. By
            default 70-290: anywhere but within 70 deg of the table. (50, 70) puts it
            on the left near the work (a median 48 deg from the cup as the head sees
            them), where the head turns less far to see it.
        sample_rate_hz: The operators' (headset's) sample rate, [Hz]: 90 by default; the
            method's filters are in seconds, so any rate of a real rig can be studied.
        latency: The operator link.
        faults: Faults the link injects (TOML table ``[faults]``: loss, duplicate,
            reorder, burst, burst_s, cut_s); none by default.
        inference: The inference of the main ("thesis") variant.
        calibrate: Also run a variant with d0 and s0 chosen on separate calibration trials.
        calibration_seed: Seed of the calibration trials (never one the study reports).
        calibration_subjects: Subjects in the calibration run.
        calibration_trials: Trials per calibration subject.
        cups: Cups on the table (1-3); the first is the operator's goal, the others make
            the goal ambiguous for the autonomy side (mode S).
        recommended: Also run the recommended preset ("recommended" variant) on the same
            trials.
        recommended_inference: The inference of the "recommended" variant: the recommended
            preset's (TOML table ``[recommended_inference]``: any of its options, each
            over the preset's value; ``surface_z = -inf`` turns the table's top off).
        operators: The subjects' kinds, given to the subjects in turn (in an order the
            seed shuffles): "standard" (focused, distracted when the bell rings) and the
            kinds of ``operators.kinds``; name a kind twice to weight it. By default
            ``DEFAULT_OPERATORS``: all but ``goal_first``.
        population: The range each subject parameter and each kind's own is drawn
            from, by name (TOML table ``[population]``: ``name = [low, high]``, or a
            number for every subject alike); the names it leaves out keep the defaults
            (``operators.population.DEFAULT_RANGES``). Always holds every name.
    """

    seed: int = 2020
    subjects: int = 6
    trials: int = 20
    modes: tuple[str, ...] = ("D", "I", "S")
    distractor_probability: float = 0.5
    time_limit_s: float = 20.0
    alpha_threshold: float = 0.5
    bell_range_s: tuple[float, float] = (0.6, 2.2)
    distractor_azimuth_deg: tuple[float, float] = (70.0, 290.0)
    sample_rate_hz: float = 90.0
    latency: LatencyModel = field(default_factory=LatencyModel)
    faults: LinkFaults = field(default_factory=LinkFaults)
    inference: InferenceConfig = field(default_factory=InferenceConfig)
    calibrate: bool = True
    calibration_seed: int = 7
    calibration_subjects: int = 3
    calibration_trials: int = 8
    cups: int = 1
    recommended: bool = True
    operators: tuple[str, ...] = DEFAULT_OPERATORS
    population: dict[str, tuple[float, float]] = field(default_factory=dict)
    recommended_inference: InferenceConfig = field(
        default_factory=lambda: InferenceConfig.preset("recommended")
    )

    def __post_init__(self) -> None:
        object.__setattr__(self, "population", population(self.population))
        if isinstance(self.cups, bool) or not isinstance(self.cups, int) or not 1 <= self.cups <= 3:
            raise ConfigError(f"cups must be 1, 2 or 3, got {self.cups!r}")
        for name in ("subjects", "trials", "calibration_subjects", "calibration_trials"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ConfigError(f"{name} must be an int >= 1, got {v!r}")
        for name in ("seed", "calibration_seed"):  # (numpy's seeds are whole numbers >= 0)
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ConfigError(f"{name} must be an int >= 0, got {v!r}")
        if not self.operators:
            raise ConfigError("operators must name at least one kind")
        kinds = operator_kinds()
        bad = [k for k in self.operators if k not in kinds]
        if bad:
            raise ConfigError(f"unknown operator kinds {bad}; kinds: {list(kinds)}")
        object.__setattr__(self, "operators", tuple(self.operators))
        if not self.modes:
            raise ConfigError("modes must name at least one mode")
        object.__setattr__(self, "modes", tuple(Mode.parse(m).value for m in self.modes))
        if not (0.0 <= self.distractor_probability <= 1.0):
            raise ConfigError("distractor_probability must be in [0, 1]")
        if not (math.isfinite(self.time_limit_s) and self.time_limit_s > 0):
            raise ConfigError(f"time_limit_s must be > 0, got {self.time_limit_s!r}")
        if not (0.0 < self.alpha_threshold < 1.0):
            raise ConfigError("alpha_threshold must be in (0, 1)")
        if not (math.isfinite(self.sample_rate_hz) and 1.0 <= self.sample_rate_hz <= 1000.0):
            raise ConfigError(f"sample_rate_hz must be in [1, 1000], got {self.sample_rate_hz!r}")
        lo, hi = self.bell_range_s
        if not (0 <= lo <= hi < self.time_limit_s):
            raise ConfigError("bell_range_s must be 0 <= lo <= hi < time_limit_s")
        az = self.distractor_azimuth_deg
        if not (
            len(az) == 2
            and all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in az)
            and all(math.isfinite(a) for a in az)
            and az[0] <= az[1] <= az[0] + 360.0
        ):
            raise ConfigError(
                "distractor_azimuth_deg must be two finite numbers [lo, hi] with "
                f"lo <= hi <= lo + 360, got {list(az)!r}"
            )
        object.__setattr__(self, "distractor_azimuth_deg", (float(az[0]), float(az[1])))
        if self.calibrate and self.calibration_seed == self.seed:
            raise ConfigError("calibration_seed must differ from seed: calibrate on other trials")

    def to_dict(self) -> dict[str, Any]:
        """The configuration as nested plain values (the TOML tables)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["latency"] = asdict(self.latency)
        out["faults"] = asdict(self.faults)
        out["inference"] = self.inference.to_dict()
        out["recommended_inference"] = self.recommended_inference.to_dict()
        out["modes"] = list(self.modes)
        out["operators"] = list(self.operators)
        out["bell_range_s"] = list(self.bell_range_s)
        out["distractor_azimuth_deg"] = list(self.distractor_azimuth_deg)
        out["population"] = {k: list(v) for k, v in self.population.items()}
        return out


def _typed(table: str, values: Any, defaults: Any, skip: tuple[str, ...] = ()) -> dict[str, Any]:
    """A TOML table's values, each of the kind its default has (a number for a number, a
    list for a tuple, ...), or a ConfigError naming the table and the key."""
    if not isinstance(values, dict):
        raise ConfigError(f"[{table}] must be a table of keys, got {values!r}")
    out = dict(values)
    for key, value in values.items():
        if key in skip or not hasattr(defaults, key):
            continue
        default = getattr(defaults, key)
        if isinstance(default, bool):
            ok = isinstance(value, bool)
            kind = "true or false"
        elif isinstance(default, int):
            ok = isinstance(value, int) and not isinstance(value, bool)
            kind = "a whole number"
        elif isinstance(default, float):
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            kind = "a number"
        elif isinstance(default, tuple):
            ok = isinstance(value, list)
            kind = "a list"
            if ok:
                out[key] = tuple(value)
        elif isinstance(default, str):
            ok = isinstance(value, str)
            kind = "a string"
        else:
            continue
        if not ok:
            raise ConfigError(f"[{table}] {key} must be {kind}, got {value!r}")
    return out


def config_from_dict(values: dict[str, Any]) -> StudyConfig:
    """Build from the TOML tables: [study], [latency], [faults], [inference],
    [recommended_inference] (options over the recommended preset), [population].

    Raises:
        ConfigError: naming unknown tables or keys, or a value of the wrong kind.
    """
    tables = sorted((*_TABLES, "study"))
    unknown_tables = sorted(set(values) - set(tables))
    if unknown_tables:
        raise ConfigError(f"unknown tables {unknown_tables}; valid: {list(tables)}")
    study = _typed("study", values.get("study", {}), _DEFAULTS)
    known = {f.name for f in fields(StudyConfig)} - set(_TABLES)
    bad = sorted(set(study) - known)
    if bad:
        raise ConfigError(f"unknown [study] keys {bad}; valid: {sorted(known)}")
    if "bell_range_s" in study and len(study["bell_range_s"]) != 2:
        raise ConfigError(
            f"[study] bell_range_s must be two numbers, got {study['bell_range_s']!r}"
        )
    lat = _typed("latency", values.get("latency", {}), LatencyModel())
    bad = sorted(set(lat) - {"mean_s", "sd_s"})
    if bad:
        raise ConfigError(f"unknown [latency] keys {bad}; valid: ['mean_s', 'sd_s']")
    faults = _typed("faults", values.get("faults", {}), LinkFaults(), skip=("cut_s",))
    valid = sorted(f.name for f in fields(LinkFaults))
    bad = sorted(set(faults) - set(valid))
    if bad:
        raise ConfigError(f"unknown [faults] keys {bad}; valid: {valid}")
    inference = values.get("inference", {})
    if not isinstance(inference, dict):
        raise ConfigError(f"[inference] must be a table of keys, got {inference!r}")
    recommended = values.get("recommended_inference", {})
    if not isinstance(recommended, dict):
        raise ConfigError(f"[recommended_inference] must be a table of keys, got {recommended!r}")
    try:
        recommended_inference = InferenceConfig.from_dict(
            {**InferenceConfig.preset("recommended").to_dict(), **recommended}
        )
    except ConfigError as exc:
        raise ConfigError(f"[recommended_inference] {exc}") from None
    ranges = values.get("population", {})
    if not isinstance(ranges, dict):
        raise ConfigError(f"[population] must be a table of name = [low, high], got {ranges!r}")
    try:
        return StudyConfig(
            **study,
            latency=LatencyModel(**lat),
            faults=LinkFaults(**faults),
            inference=InferenceConfig.from_dict(inference),
            population=ranges,
            recommended_inference=recommended_inference,
        )
    except TypeError as exc:  # a value of a kind no check above names
        raise ConfigError(f"bad value in the study configuration: {exc}") from None


def load_config(path: str | Path | None) -> StudyConfig:
    """Read a study TOML file; None gives the defaults.

    Raises:
        ConfigError: for a malformed file or bad values.
        FileNotFoundError: if the file does not exist.
    """
    if path is None:
        return StudyConfig()
    try:
        data = tomllib.loads(read_text(path))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    except DataFormatError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    try:
        return config_from_dict(data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


#: The defaults, for the kinds of the [study] keys.
_DEFAULTS = StudyConfig()
#: The fields of StudyConfig that are TOML tables of their own, not [study] keys.
_TABLES = ("latency", "faults", "inference", "population", "recommended_inference")


def dump_toml(config: StudyConfig) -> str:
    """The configuration as TOML text (written next to the results)."""

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if v is None:
            return '"none"'
        return repr(v)

    d = config.to_dict()
    lines = ["[study]"]
    for k, v in d.items():
        if k in _TABLES:
            continue
        lines.append(f"{k} = {value(v)}")
    lines += ["", "[latency]"] + [f"{k} = {value(v)}" for k, v in d["latency"].items()]
    lines += ["", "[faults]"]
    lines += [f"{k} = {value(v)}" for k, v in d["faults"].items() if v is not None]
    lines += ["", "[inference]"]
    for k, v in d["inference"].items():
        if v is not None:
            lines.append(f"{k} = {value(v)}")
    lines += ["", "[recommended_inference]"]
    for k, v in d["recommended_inference"].items():
        if v is not None:
            lines.append(f"{k} = {value(v)}")
        elif k == "surface_z":  # None, where the preset's is a height: off, as TOML says it
            lines.append(f"{k} = -inf")
    lines += ["", "[population]"] + [f"{k} = {value(v)}" for k, v in d["population"].items()]
    return "\n".join(lines) + "\n"
