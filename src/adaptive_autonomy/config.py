"""Configuration of the head-hand inference."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from .attention import AttentionParams
from .errors import ConfigError
from .geometry import PARALLEL_TOL
from .quaternion import parse_axis

#: Accepted samples are summed in blocks of this many (see docs/method.md, "Window").
WINDOW_BLOCK = 512
#: What alpha may be made of (``InferenceConfig.confidence``).
CONFIDENCES = ("thesis", "gaze", "both")
#: The named presets: the options each sets (the rest keep the class's defaults).
PRESETS: dict[str, dict[str, Any]] = {
    "thesis": {},
    "recommended": {
        "window_s": 0.3,
        "distance_scale": 0.1,
        "sigma_scale": 0.3,
        "rays": True,
        "confidence": "gaze",
        "gaze_cone_deg": 40.0,
        "gaze_softness_deg": 6.0,
        "gaze_lead_s": 0.1,
        "gaze_lead_gain": 2.0,
        "gaze_lead_adapt": True,
        "gaze_lead_wander": True,
        "gaze_ray_m": 1.0,
        "gaze_return_deg": 15.0,
        "release_s": 0.25,
        "hold_s": 0.15,
        "trust_alpha": 0.5,
        "still_mps": 0.3,
        "agreement_m": 0.1,
        "pull_ahead": True,
        "surface_z": 0.0,
    },
}


@dataclass(frozen=True)
class InferenceConfig:
    """Parameters of :class:`~adaptive_autonomy.inference.HeadHandInference`.

    The defaults are the thesis's method exactly; every other value is a named option
    documented in docs/method.md.

    Attributes:
        window_s: The window holds the accepted samples with timestamps in
            ``(t - window_s, t]``, [s].
        max_samples: Optional cap on the number of samples in the window (the latest
            ones are kept). None: no cap.
        distance_scale: d0 in ``alpha = erf(d0 / d) * erf(s0 / sigma_n)``, [m]. Thesis: 1.
        sigma_scale: s0 in the same formula, [m]. Thesis: 1.
        rays: Keep the closest points in front of the head and the proxy (t, u >= 0)
            instead of anywhere on the two lines. Thesis: False.
        forward_axis: The axis of a pose that points forward: "+x" (thesis, ROS), "-z",
            "+z", ... or a 3-vector. Adapters should convert instead where they can.
        parallel_tol: Lines with sin^2(angle) at or below this are parallel.
        max_abs_position: A position coordinate larger than this in magnitude rejects the
            sample, so that no arithmetic overflows, [m].
        confidence: What alpha is made of (:mod:`~adaptive_autonomy.attention`):
            "thesis" (the erf product), "gaze" (the head's ray on the hand's work) or
            "both" (their product). Thesis: "thesis".
        gaze_cone_deg: Half-angle of the cone around the head-to-proxy direction within
            which the head counts as on the work, [deg].
        gaze_softness_deg: Width of the score's logistic edge, [deg].
        gaze_lead_s: What the gaze angle grew over this last stretch is added (times
            ``gaze_lead_gain``) before it is scored (a turn away is caught early), [s].
        gaze_lead_gain: How many times the growth over ``gaze_lead_s`` is added: the
            angle is scored ``gaze_lead_gain * gaze_lead_s`` ahead at the head's mean
            speed over ``gaze_lead_s``. 1: once.
        gaze_lead_noise: When > 0, the growth over ``gaze_lead_s`` counts only beyond
            this many times the tracker's own spread of it: the running RMS of the growth
            (time constant 2 s, starting at 1 deg; each sample's growth counts in it at
            most as 3 times the RMS, or 1 deg if that is more), so that a noisy head
            tracker's jitter is not read as a turn. 0: the whole growth.
        gaze_lead_adapt: The lead follows the head tracker's jitter, read as the samples
            stream from the second differences of the head's forward direction (a
            running mean over 2 s, each sample counting at most 3 times the estimate):
            below 1.5 deg a sample the whole growth (a headset's tracker, where each
            sample of a turn counts); from 1.5 to 2.5 deg, the growth beyond k times its
            RMS as for ``gaze_lead_noise``, k rising from 0 to 2; and from 3.5 to 4.5
            deg the gain ``gaze_lead_gain`` fades to 0 (a tracker that noisy has no lead
            worth reading). ``gaze_lead_noise``, when set, is the least k. False
            (thesis): the lead as set.
        gaze_lead_wander: With ``gaze_lead_adapt``, the noise the lead follows also
            counts the head's wander over the lead's span: the same running mean of
            second differences, taken half of ``gaze_lead_s`` apart (white noise reads
            the same at either lag; a tracker that smooths its noise reads quiet from one
            sample to the next while its ray wanders over the span). The lead follows
            sqrt(j^2 + 2.01 (w^2 - j^2)), j the jitter and w the wander (j where w <= j):
            what w reads beyond j counts as noise smoothed over the span, which the
            lead's growth carries 1.42 times as much of as white noise that reads the
            same (docs/method.md). False (thesis): the jitter alone. Without
            ``gaze_lead_adapt`` it does nothing.
        gaze_ray_m: When > 0, the gaze angle is the smaller of the angles to the proxy
            and to the point of the proxy's forward ray, within this distance of the
            proxy, nearest the head's ray: the head counts as on the work when it looks
            at the hand or where the hand points, up to this far (the thesis's premise:
            both rays meet at the target), [m]. 0: at the proxy only.
        gaze_return_deg: When > 0, once the gaze score has fallen below 0.5 it is 0
            while the gaze angle is more than this many degrees past the least angle
            over ``gaze_lead_s`` at that moment (where the head turned from), until the
            head is back within it (a shift that never goes that far ends once its
            score is back at 0.5 and the angle no longer grows): a look away ends when
            the head comes back, not when it stops, so a distractor near the work,
            inside the cone, stays caught, [deg]. 0: off.
        gaze_gripper: The gaze angle is also the smaller of it and the angle to the
            robot's gripper, where the driver gives the gripper's position (the
            pipeline gives the robot state's; ``infer_batch`` takes ``gripper_pos``): an
            operator who watches the arm is on the work, even where the arm lags the
            hand (docs/method.md). Without a gripper position it does nothing. False
            (thesis): the hand's work only.
        release_s: Attack and release: alpha drops at once and rises with this time
            constant, [s]. 0 (thesis): alpha is the score itself.
        hold_s: With ``release_s``: alpha rises only after the score has stayed at or
            above 0.5 this long, [s].
        trust_alpha: While alpha is below this, the rubber target heads for the last
            trusted inferred target, not the current one. 0 (thesis): never.
        still_mps: While alpha is at or above ``trust_alpha``, the rubber target's pull
            toward the inferred target scales with the proxy's speed (over
            ``gaze_lead_s``), full from this speed up, [m/s]: a hand at rest puts the
            arm where it holds the proxy. 0 (thesis): always the full pull.
        agreement_m: While alpha is at or above ``trust_alpha``, the rubber target's pull
            toward the inferred target is also scaled by ``erf(agreement_m / d)``, d the
            distance between the head's and the proxy's lines at this sample (the
            thesis's d): where the two rays do not meet, their midpoint is no target to
            pull the arm to (a head that points below the work, a proxy held off its
            aim), and the arm goes where the hand holds the proxy, [m]. 0 (thesis): the
            full pull whatever d is.
        pull_ahead: While alpha is at or above ``trust_alpha``, the rubber target's pull
            keeps no part that points back against the hand's motion (the proxy's
            displacement over ``gaze_lead_s``): the part across the motion and ahead of
            it stays. The inferred target is a window's mean and the trusted target
            ``gaze_lead_s`` old, so while the hand moves they lie behind it, and the
            pull toward them held the arm back in every reach (docs/method.md, "Ahead
            of the hand"). False (thesis): the whole pull.
        surface_z: The height of the work surface (the table's top) in the pipeline's
            frame, z up, [m]. While alpha is at or above ``trust_alpha``, the pull toward
            an inferred target below it fades linearly with the depth h, to nothing at
            ``attention.SURFACE_FADE_M`` (0.1 m) down: where the rays meet under the
            table, they do not meet at anything the operator can mean (a head and a
            proxy that both point low), and the arm goes where the hand holds the proxy.
            The recommended preset's 0 is docs/conventions.md's world: the robot's base at
            the origin, standing on the table. None (thesis; ``-inf`` in a TOML file,
            which has no null): no surface.
        max_jump_s: A stamp more than this past the newest accepted one is dropped, [s]
            (:mod:`~adaptive_autonomy.stamps`: one far-future stamp cannot latch the
            stream).
        resync_samples: This many stamps in a row, each jumped more than ``max_jump_s``
            from the newest accepted one (ahead or behind) and consistent among
            themselves, make a new time base: a source that restarted its clock.
    """

    window_s: float = 0.5
    max_samples: int | None = None
    distance_scale: float = 1.0
    sigma_scale: float = 1.0
    rays: bool = False
    forward_axis: str | tuple[float, float, float] = "+x"
    parallel_tol: float = PARALLEL_TOL
    max_abs_position: float = 1e6
    confidence: str = "thesis"
    gaze_cone_deg: float = 40.0
    gaze_softness_deg: float = 6.0
    gaze_lead_s: float = 0.1
    gaze_lead_gain: float = 1.0
    gaze_lead_noise: float = 0.0
    gaze_lead_adapt: bool = False
    gaze_lead_wander: bool = False
    gaze_ray_m: float = 0.0
    gaze_return_deg: float = 0.0
    gaze_gripper: bool = False
    release_s: float = 0.0
    hold_s: float = 0.0
    trust_alpha: float = 0.0
    still_mps: float = 0.0
    agreement_m: float = 0.0
    pull_ahead: bool = False
    surface_z: float | None = None
    max_jump_s: float = 2.0
    resync_samples: int = 3

    def __post_init__(self) -> None:
        def positive(name: str) -> None:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{name} must be finite and > 0, got {value!r}")

        for name in (
            "window_s", "distance_scale", "sigma_scale", "max_abs_position",
            "gaze_cone_deg", "gaze_softness_deg", "max_jump_s",
        ):  # fmt: skip
            positive(name)
        if (
            isinstance(self.resync_samples, bool)
            or not isinstance(self.resync_samples, int)
            or self.resync_samples < 1
        ):
            raise ConfigError(f"resync_samples must be an int >= 1, got {self.resync_samples!r}")
        if self.confidence not in CONFIDENCES:
            raise ConfigError(f"unknown confidence {self.confidence!r}; valid: {list(CONFIDENCES)}")
        for name in (
            "gaze_lead_s", "gaze_lead_gain", "gaze_lead_noise", "gaze_ray_m",
            "gaze_return_deg", "release_s", "hold_s", "still_mps", "agreement_m",
        ):  # fmt: skip
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"{name} must be finite and >= 0, got {value!r}")
        if self.surface_z is not None:
            z = self.surface_z
            if isinstance(z, bool) or not isinstance(z, (int, float)) or z != z or z == math.inf:
                raise ConfigError(f"surface_z must be a finite number or None, got {z!r}")
            object.__setattr__(self, "surface_z", None if z == -math.inf else float(z))
        if isinstance(self.trust_alpha, bool) or not (0.0 <= self.trust_alpha <= 1.0):
            raise ConfigError(f"trust_alpha must be in [0, 1], got {self.trust_alpha!r}")
        if self.max_samples is not None and (
            isinstance(self.max_samples, bool)
            or not isinstance(self.max_samples, int)
            or self.max_samples < 1
        ):
            raise ConfigError(f"max_samples must be None or an int >= 1, got {self.max_samples!r}")
        for name in ("rays", "gaze_lead_adapt", "gaze_lead_wander", "gaze_gripper", "pull_ahead"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if not (0.0 <= self.parallel_tol < 1.0):
            raise ConfigError(f"parallel_tol must be in [0, 1), got {self.parallel_tol!r}")
        axis = parse_axis(self.forward_axis)
        if not isinstance(self.forward_axis, str):
            object.__setattr__(self, "forward_axis", axis)

    @property
    def attention(self) -> AttentionParams:
        """The attention options in the units the filter works in (radians)."""
        return AttentionParams(
            gaze=self.confidence in ("gaze", "both"),
            thesis=self.confidence in ("thesis", "both"),
            cone=math.radians(self.gaze_cone_deg),
            softness=math.radians(self.gaze_softness_deg),
            lead_s=float(self.gaze_lead_s),
            release_s=float(self.release_s),
            hold_s=float(self.hold_s),
            trust_alpha=float(self.trust_alpha),
            still_mps=float(self.still_mps),
            lead_gain=float(self.gaze_lead_gain),
            ray_m=float(self.gaze_ray_m),
            lead_noise=float(self.gaze_lead_noise),
            adapt=self.gaze_lead_adapt,
            wander=self.gaze_lead_wander,
            ret=math.radians(self.gaze_return_deg),
            gripper=self.gaze_gripper,
            ahead=self.pull_ahead,
            agree_m=float(self.agreement_m),
            surface=-math.inf if self.surface_z is None else self.surface_z,
        )

    @classmethod
    def preset(cls, name: str) -> InferenceConfig:
        """A named whole behaviour: "thesis" (the thesis's method exactly, the class's
        defaults) or "recommended" (docs/method.md, "Presets").

        Raises:
            ConfigError: for an unknown name, listing the presets.
        """
        if name not in PRESETS:
            raise ConfigError(f"unknown preset {name!r}; presets: {list(PRESETS)}")
        return cls(**PRESETS[name])

    @property
    def axis(self) -> tuple[float, float, float]:
        """The forward axis as a unit 3-tuple."""
        return parse_axis(self.forward_axis)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> InferenceConfig:
        """Build from a mapping (a TOML table, ROS parameters), naming unknown keys.

        Raises:
            ConfigError: for an unknown key or a bad value.
        """
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ConfigError(f"unknown inference options {unknown}; valid: {sorted(known)}")
        vals = dict(values)
        if isinstance(vals.get("forward_axis"), list):
            vals["forward_axis"] = tuple(vals["forward_axis"])
        return cls(**vals)

    def to_dict(self) -> dict[str, Any]:
        """The configuration as a plain dict."""
        return asdict(self)
