"""An operator kind of one's own (``operators.register_kind``): written here against the
Operator protocol alone, it runs in the study like a built-in kind (its own parameters
drawn per subject, settable in [population], its rows and per-kind figures), in worker
processes too; bad registrations are clear errors."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest

from adaptive_autonomy import operators
from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.operators import kinds, population, register_kind
from adaptive_autonomy.pipeline import RobotState, Sample
from adaptive_autonomy.quaternion import look_rotation, quat_from_axis_angle, quat_multiply
from adaptive_autonomy.trials.config import StudyConfig
from adaptive_autonomy.trials.protocol import plan_trials

HEAD = np.array([-0.3, -0.7, 0.85])
SRC = str(Path(__file__).resolve().parents[2] / "src")


@dataclass
class Straight:
    """A plain operator: the hand goes straight to the cup in ``reach_s`` and closes;
    the head looks at the hand, or at the distractor for a second after the bell.
    ``straight_s``: the reach's duration, [s]."""

    subject: object
    distraction: object = None
    straight_s: float = 2.0

    def reset(self, robot: RobotState, rng: np.random.Generator) -> None:
        self._start = robot.gripper.position.copy()
        self._cup = robot.cups[0].position.copy()

    def distraction_interval(self) -> tuple[float, float] | None:
        if self.distraction is None:
            return None
        bell = self.distraction.bell_s
        return (bell + 0.3, bell + 1.3)

    def sample(self, t: float, robot: RobotState) -> Sample:
        s = min(t / self.straight_s, 1.0)
        hand = self._start + s * (self._cup - self._start)
        away = self.distraction_interval()
        look = hand
        if away is not None and away[0] <= t < away[1]:
            look = np.asarray(self.distraction.position)
        head = Pose(HEAD, look_rotation(look - HEAD))
        proxy = Pose(hand, look_rotation(self._cup - self._start + 1e-9))
        return Sample(t, head, proxy, True, s >= 1.0)


@contextmanager
def registry_restored() -> Iterator[None]:
    """The registry of kinds as it was, whatever is registered meanwhile."""
    live = (operators.KINDS, operators.OPERATORS, kinds.KIND_RANGES, population.DEFAULT_RANGES)
    saved = [dict(d) for d in live]
    try:
        yield
    finally:
        for d, old in zip(live, saved, strict=True):
            d.clear()
            d.update(old)


@pytest.fixture
def straight():
    """Register the kind for one test, and take it away after."""
    with registry_restored():
        register_kind("straight", Straight, {"straight_s": (1.5, 2.5)})
        yield


def test_a_registered_kind_is_drawn_and_its_range_is_settable(straight) -> None:
    cfg = StudyConfig(subjects=2, trials=3, operators=("straight",), calibrate=False)
    specs = plan_trials(cfg)
    assert {s.kind for s in specs} == {"straight"}
    assert all(1.5 <= dict(s.kind_params)["straight_s"] <= 2.5 for s in specs)
    fixed = StudyConfig(subjects=2, trials=3, operators=("straight",), calibrate=False,
                        population={"straight_s": 1.8})  # fmt: skip
    assert {dict(s.kind_params)["straight_s"] for s in plan_trials(fixed)} == {1.8}
    op = specs[0].operator()
    assert isinstance(op, Straight)
    assert op.straight_s == dict(specs[0].kind_params)["straight_s"]


def test_a_registered_kind_runs_in_the_study_on_two_workers(straight, tmp_path) -> None:
    pytest.importorskip("mujoco")
    from adaptive_autonomy.study.experiment import run_experiment

    cfg = StudyConfig(subjects=2, trials=4, operators=("straight", "glance"),
                      calibrate=False, seed=5)  # fmt: skip
    summary = run_experiment(cfg, tmp_path, jobs=2, figures=False)
    rows = (tmp_path / "trials.csv").read_text().splitlines()
    header = rows[0].split(",")
    kind_col = header.index("operator_kind")
    kinds_seen = {r.split(",")[kind_col] for r in rows[1:]}
    assert kinds_seen == {"straight", "glance"}
    per_kind = summary["variants"]["recommended"]["safety_goals_by_kind"]
    assert "straight" in per_kind
    ok = header.index("success")
    assert any(r.split(",")[ok] in ("1", "True") for r in rows[1:] if "straight" in r)


@pytest.mark.parametrize(
    ("name", "cls", "ranges", "words"),
    [
        ("glance", Straight, None, "exists already"),
        ("standard", Straight, None, "needs a name"),
        ("two words", Straight, None, "needs a name"),
        ("statue", object, None, "lacks the Operator methods"),
        ("statue", Straight, {"reaction_s": (0.1, 0.2)}, "names taken already"),
        ("statue", Straight, {"straight_s": (0.1, 0.2)}, "names taken already"),
        ("statue", Straight, {"speed": (2.0, 1.0)}, "finite low <= high"),
    ],
)
def test_a_bad_registration_is_a_clear_error(straight, name, cls, ranges, words) -> None:
    with pytest.raises(ConfigError) as e:
        register_kind(name, cls, ranges)
    assert words in str(e.value)


def test_registering_again_needs_replace(straight) -> None:
    with pytest.raises(ConfigError, match="exists already"):
        register_kind("straight", Straight)
    register_kind("straight", Straight, {"straight_s": (3.0, 3.0)}, replace=True)
    cfg = StudyConfig(subjects=1, trials=1, operators=("straight",), calibrate=False)
    assert dict(plan_trials(cfg)[0].kind_params)["straight_s"] == 3.0
    assert math.isclose(population.DEFAULT_RANGES["reach_s"][0], 2.5)  # the subject's own


PEEK = '''
from dataclasses import dataclass

from adaptive_autonomy.operators import register_kind
from adaptive_autonomy.operators.kinds import GlanceOperator


@dataclass
class Peek(GlanceOperator):
    """A glance, as a kind of its own with a parameter of its own."""

    peek_s: float = 0.25


register_kind("peek", Peek, {"peek_s": (0.2, 0.3)})
'''


def _aa(*args: str, cwd) -> subprocess.CompletedProcess[str]:  # type: ignore[no-untyped-def]
    return subprocess.run(
        [sys.executable, "-m", "adaptive_autonomy", *args], capture_output=True, text=True,
        timeout=300, cwd=cwd, env={**os.environ, "PYTHONPATH": SRC},
    )  # fmt: skip


def test_aa_experiment_imports_a_module_that_registers_a_kind(tmp_path) -> None:
    pytest.importorskip("mujoco")
    (tmp_path / "peek_ops.py").write_text(PEEK)
    (tmp_path / "study.toml").write_text(
        '[study]\nsubjects = 1\ntrials = 3\noperators = ["peek"]\ncalibrate = false\n'
        "[population]\npeek_s = 0.22\n"
    )
    done = _aa("experiment", "--import", "peek_ops", "--config", "study.toml", "--out", "out",
               "--jobs", "2", cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    rows = (tmp_path / "out" / "trials.csv").read_text().splitlines()
    col = rows[0].split(",").index("operator_kind")
    assert {r.split(",")[col] for r in rows[1:]} == {"peek"}
    assert "peek_s = [0.22, 0.22]" in (tmp_path / "out" / "config.toml").read_text()
    # Without the import the kind is unknown: one clear line, exit 2.
    bad = _aa("experiment", "--config", "study.toml", "--out", "out2", cwd=tmp_path)
    assert bad.returncode == 2 and "unknown" in bad.stderr and "peek" in bad.stderr
    missing = _aa("sweep", "spec.toml", "--out", "o", "--import", "nowhere_ops", cwd=tmp_path)
    assert missing.returncode == 2
    assert "--import nowhere_ops: ModuleNotFoundError" in missing.stderr


@dataclass
class Broken(Straight):
    """Raises once the reach is under way: a bug in an operator of one's own."""

    def sample(self, t: float, robot: RobotState) -> Sample:
        if t > 0.3:
            raise ValueError("my operator broke")
        return super().sample(t, robot)


def test_an_operator_that_raises_is_named_with_its_trial(straight, tmp_path) -> None:
    pytest.importorskip("mujoco")
    from adaptive_autonomy.errors import TrialError
    from adaptive_autonomy.study.experiment import run_experiment

    register_kind("broken", Broken)
    cfg = StudyConfig(subjects=1, trials=2, operators=("broken",), calibrate=False)
    with pytest.raises(TrialError) as e:
        run_experiment(cfg, tmp_path, jobs=2, figures=False)
    text = str(e.value)
    assert "operator kind 'broken'" in text and "subject 1, trial" in text
    assert "ValueError: my operator broke at test_register.py:" in text


def _apart_example(toml: str) -> StudyConfig:
    """examples/operator_apart.py imported anew (it registers its kinds in the registry
    of the moment), and the study of ``examples/<toml>``."""
    from adaptive_autonomy.cli.common import import_modules
    from adaptive_autonomy.trials.config import load_config

    examples = Path(__file__).resolve().parents[2] / "examples"
    sys.modules.pop("operator_apart", None)
    import_modules([str(examples / "operator_apart.py")])
    return load_config(examples / toml)


def test_the_example_operator_written_apart_runs_its_study(tmp_path) -> None:
    """examples/operator_apart.py with examples/operator-apart.toml, as docs/study.md
    runs them (a few trials of each mode): its kind registers, its parameters are drawn
    from the TOML's ranges, and its trials run to their end in the cell."""
    pytest.importorskip("mujoco")
    from adaptive_autonomy.presets import preset
    from adaptive_autonomy.study.runner import run_trials

    with registry_restored():
        cfg = _apart_example("operator-apart.toml")
        specs = plan_trials(cfg)
        assert {s.kind for s in specs} == {"apart"} and len(specs) == 240
        assert all(10.0 <= dict(s.kind_params)["tilt_deg"] <= 25.0 for s in specs)
        picked = [next(s for s in specs if s.mode == m and s.distractor) for m in "DIS"]
        out = run_trials(picked, cfg, "recommended", preset("recommended"))
        for o in out:
            assert o.row["operator_kind"] == "apart"
            assert float(o.row["distraction_start_s"]) > float(o.row["bell_s"])
        assert any(int(o.row["success"]) for o in out)


def test_the_example_operator_mirrored_points_head_and_proxy_above() -> None:
    """examples/operator_apart.py's apart_above (docs/study.md, "An operator written
    apart"): drawn from the above_ ranges of its TOML, and the same operator as apart
    but for the signs: on the same draws its head points above where apart's does and
    its proxy is held above, while apart's are below."""
    from adaptive_autonomy.geometry import forward_scalar

    with registry_restored():
        cfg = _apart_example("operator-apart-above.toml")
        specs = plan_trials(cfg)
        assert {s.kind for s in specs} == {"apart_above"}
        params = dict(specs[0].kind_params)
        assert set(params) == {"above_pace_away", "above_offset_deg", "above_tilt_deg"}
        assert 10.0 <= params["above_tilt_deg"] <= 25.0
        own = {k.removeprefix("above_"): v for k, v in params.items()}
        robot = RobotState(0.0, Pose((0.5, 0.0, 0.35)), (Pose((0.75, 0.2, 0.06)),))
        ups = {}
        for name, kw in (("apart", own), ("apart_above", params)):
            op = kinds.KINDS[name](**kw)
            op.reset(robot, np.random.default_rng(5))
            s = op.sample(0.5, robot)
            head = forward_scalar(*s.head.wxyz.tolist(), (1.0, 0.0, 0.0))
            proxy = forward_scalar(*s.proxy.wxyz.tolist(), (1.0, 0.0, 0.0))
            ups[name] = (op.offset[1], head[2], proxy[2])
        (pitch_a, head_a, proxy_a), (pitch_b, head_b, proxy_b) = ups["apart"], ups["apart_above"]
        assert pitch_a < 0.0 < pitch_b and pitch_a == -pitch_b  # the same draw, mirrored
        assert head_b > head_a and proxy_b > proxy_a


#: A quarter turn about y that takes the body's -z axis to +x: a head looking along -z.
MINUS_Z_FORWARD = np.array([math.cos(math.pi / 4), 0.0, -math.sin(math.pi / 4), 0.0])


@dataclass
class WebXRHead(Straight):
    """Straight, with its head posed as WebXR poses it: looking along its -z axis."""

    def sample(self, t: float, robot: RobotState) -> Sample:
        s = super().sample(t, robot)
        head = Pose(s.head.position, quat_multiply(s.head.wxyz, MINUS_Z_FORWARD))
        return Sample(s.t, head, s.proxy, s.tracking, s.gripper_closed)


@dataclass
class Tuples(Straight):
    """Returns its sample as a plain tuple, not as a Sample."""

    def sample(self, t: float, robot: RobotState) -> Sample:
        s = super().sample(t, robot)
        return (s.t, s.head, s.proxy)  # type: ignore[return-value]


def _hints_beside_straight(name: str, cls: type, **kw: object) -> list[str]:
    """The check before the study (operator_hints) of a small study of straight and
    ``cls`` registered as ``name``; ``kw`` goes to operator_hints."""
    pytest.importorskip("mujoco")
    from adaptive_autonomy.study.runner import operator_hints

    register_kind(name, cls, replace=True)
    cfg = StudyConfig(subjects=2, trials=2, operators=("straight", name), calibrate=False)
    return operator_hints(plan_trials(cfg), **kw)  # type: ignore[arg-type]


def test_a_kind_looking_along_another_axis_is_pointed_out_before_its_study(straight) -> None:
    from adaptive_autonomy.study.runner import operator_hints

    ours = ("standard", *sorted(kinds.KINDS))  # the built-in kinds, and straight
    hints = _hints_beside_straight("webxr_head", WebXRHead)
    assert len(hints) == 1, hints
    assert "operator kind 'webxr_head'" in hints[0] and "its -z axis" in hints[0]
    # Every built-in kind looks along +x: none is pointed out, on the study's seeds.
    for seed in (2020, 2021, 7, 11):
        every = StudyConfig(seed=seed, operators=ours, subjects=12, calibrate=False)
        assert operator_hints(plan_trials(every)) == [], seed


@dataclass
class Millimetres(Straight):
    """Straight, written in millimetres."""

    def sample(self, t: float, robot: RobotState) -> Sample:
        s = super().sample(t, robot)
        head = Pose(1000.0 * s.head.position, s.head.wxyz)
        proxy = Pose(1000.0 * s.proxy.position, s.proxy.wxyz)
        return Sample(s.t, head, proxy, s.tracking, s.gripper_closed)


@dataclass
class OwnClock(Straight):
    """Straight, stamping its samples with a clock of its own (1000 s ahead)."""

    def sample(self, t: float, robot: RobotState) -> Sample:
        s = super().sample(t, robot)
        return Sample(t + 1000.0, s.head, s.proxy, s.tracking, s.gripper_closed)


def test_a_kind_that_stamps_with_a_clock_of_its_own_is_pointed_out(straight) -> None:
    """The session labels the look away and times the bell in the t it asks for: a
    sample stamped otherwise would be measured against the wrong instants."""
    hints = _hints_beside_straight("own_clock", OwnClock)
    assert hints == [
        "operator kind 'own_clock': its samples' t is up to 1e+03 s from the t sample() is"
        " called with: the study measures the look away, the bell and the link in that"
        " time, so stamp each sample with the t it is asked for"
    ]


def test_a_kind_written_in_millimetres_is_pointed_out_before_its_study(straight) -> None:
    hints = _hints_beside_straight("millimetres", Millimetres)
    assert len(hints) == 1, hints
    assert hints[0].startswith("operator kind 'millimetres': the head is a median")
    assert "convert millimetres or centimetres to metres" in hints[0]


@dataclass
class Jittery(Straight):
    """Straight, its head's direction with 3° of white noise a sample on each axis (a
    camera's head-pose estimate, not a headset's)."""

    def sample(self, t: float, robot: RobotState) -> Sample:
        s = super().sample(t, robot)
        rng = np.random.default_rng(round(t * 1000.0))
        turn = quat_from_axis_angle((0.0, 1.0, 0.0), float(rng.normal(scale=math.radians(3))))
        yaw = quat_from_axis_angle((0.0, 0.0, 1.0), float(rng.normal(scale=math.radians(3))))
        head = Pose(s.head.position, quat_multiply(quat_multiply(yaw, s.head.wxyz), turn))
        return Sample(s.t, head, s.proxy, s.tracking, s.gripper_closed)


@dataclass
class Smoothed(Straight):
    """Straight, its head turned on its yaw and pitch by 5° of noise through a low-pass of
    0.1 s, drawn at reset on a 1 ms grid (a tracker that smooths a noisy head-pose
    estimate: each sample near the last)."""

    def reset(self, robot: RobotState, rng: np.random.Generator) -> None:
        super().reset(robot, rng)
        a, sd = math.exp(-0.001 / 0.1), math.radians(5.0)
        e = rng.normal(0.0, sd, 2)
        self._noise = []
        for _ in range(30_000):
            e = a * e + math.sqrt(1.0 - a * a) * rng.normal(0.0, sd, 2)
            self._noise.append(e)

    def sample(self, t: float, robot: RobotState) -> Sample:
        s = super().sample(t, robot)
        yaw, pitch = self._noise[min(round(t * 1000.0), len(self._noise) - 1)]
        turn = quat_from_axis_angle((0.0, 1.0, 0.0), float(pitch))
        side = quat_from_axis_angle((0.0, 0.0, 1.0), float(yaw))
        head = Pose(s.head.position, quat_multiply(quat_multiply(side, s.head.wxyz), turn))
        return Sample(s.t, head, s.proxy, s.tracking, s.gripper_closed)


def test_a_kind_whose_tracker_smooths_its_head_is_pointed_out_before_its_study(
    straight,
) -> None:
    """Slow noise of several degrees reads small from one sample to the next, so a lead
    that follows the jitter alone keeps it whole and reads the wander as turns: with the
    recommended preset's ``gaze_lead_wander`` off, the check says so and names it. With
    the preset as it is (its lead follows the wander), the lead off, or the thesis's
    preset, nothing."""
    from adaptive_autonomy.presets import preset

    jitter_only = replace(preset("recommended").inference, gaze_lead_wander=False)
    hints = _hints_beside_straight("smoothed", Smoothed, inference=jitter_only)
    assert len(hints) == 1, hints
    assert hints[0].startswith("operator kind 'smoothed': its head's direction wanders by about")
    assert "give the inference option gaze_lead_wander = true (a study's" in hints[0]
    off = replace(preset("recommended").inference, gaze_lead_gain=0.0)
    for inference in (None, off, preset("thesis").inference):
        assert _hints_beside_straight("smoothed", Smoothed, inference=inference) == []


def test_a_kind_whose_head_jitters_is_pointed_out_before_its_study(straight) -> None:
    """A gaze lead counted whole reads several degrees of tracker noise a sample as turns
    away; with it, the check says so and names the option that is made for it. The
    recommended preset's lead follows the jitter (``gaze_lead_adapt``), and the thesis's
    preset has none: nothing to point out. (The built-in kinds are silent on the
    study's seeds: the test above.)"""
    from adaptive_autonomy.presets import preset

    whole = replace(preset("recommended").inference, gaze_lead_adapt=False)
    hints = _hints_beside_straight("jittery", Jittery, inference=whole)
    assert len(hints) == 1, hints
    assert hints[0].startswith("operator kind 'jittery': its head's direction jitters by about")
    sd = float(hints[0].split("about ")[1].split("°")[0])
    # (Under 3°: the yaw turns about the world's vertical while the head looks down at the
    # hand, which moves its ray by less than the angle; and 1.8 s at 90 Hz is a sample.)
    assert 2.2 <= sd <= 3.6
    assert (
        "give the inference option gaze_lead_adapt = true (a study's [recommended_inference]"
        in (hints[0])
    )
    beyond = replace(whole, gaze_lead_noise=2.0)  # copes with 3°, as the study's TOML may set
    for inference in (None, beyond, preset("thesis").inference):
        assert _hints_beside_straight("jittery", Jittery, inference=inference) == []


def _errors_before_and_in_the_study(kind: str, cls: type) -> list[str]:
    """The TrialError of a one-trial study of ``cls``: from the check before the study
    (operator_hints), and from the trial itself (run_trials)."""
    pytest.importorskip("mujoco")
    from adaptive_autonomy.errors import TrialError
    from adaptive_autonomy.presets import preset
    from adaptive_autonomy.study.runner import operator_hints, run_trials

    register_kind(kind, cls)
    cfg = StudyConfig(subjects=1, trials=1, operators=(kind,), calibrate=False)
    specs = plan_trials(cfg)
    texts = []
    for run in (lambda: operator_hints(specs),
                lambda: run_trials(specs, cfg, "recommended", preset("recommended"))):  # fmt: skip
        with pytest.raises(TrialError) as e:
            run()
        texts.append(str(e.value))
    return texts


def test_a_sample_that_is_no_sample_is_a_clear_error(straight) -> None:
    for text in _errors_before_and_in_the_study("tuples", Tuples):
        assert "operator kind 'tuples'" in text
        assert "Tuples.sample() returned a tuple, not an adaptive_autonomy.pipeline" in text


WEBXR_OPS = '''
import numpy as np

from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.operators import register_kind
from adaptive_autonomy.operators.kinds import GlanceOperator
from adaptive_autonomy.pipeline import Sample
from adaptive_autonomy.quaternion import quat_multiply

MINUS_Z_FORWARD = np.array({q!r})


class WebXRGlance(GlanceOperator):
    """Our glance, its head posed as WebXR poses one: looking along its -z axis."""

    def sample(self, t, robot):
        s = super().sample(t, robot)
        head = Pose(s.head.position, quat_multiply(s.head.wxyz, MINUS_Z_FORWARD))
        return Sample(s.t, head, s.proxy, s.tracking, s.gripper_closed)


register_kind("webxr_head", WebXRGlance)
'''


def test_aa_experiment_warns_of_a_kind_looking_along_another_axis(tmp_path) -> None:
    pytest.importorskip("mujoco")
    q = MINUS_Z_FORWARD.tolist()
    (tmp_path / "webxr_ops.py").write_text(WEBXR_OPS.format(q=q))
    (tmp_path / "study.toml").write_text(
        '[study]\nsubjects = 1\ntrials = 2\nmodes = ["D"]\noperators = ["webxr_head"]\n'
        "calibrate = false\n"
    )
    done = _aa("experiment", "--import", "webxr_ops.py", "--config", "study.toml", "--out",
               "out", cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    warned = [line for line in done.stderr.splitlines() if "warning" in line]
    assert len(warned) == 1 and "operator kind 'webxr_head'" in warned[0], done.stderr
    assert "its -z axis" in warned[0] and "docs/conventions.md" in warned[0]


@pytest.mark.parametrize("interval", [(3.0, 1.0), (math.nan, 2.0), "soon", (1.0,)])
def test_a_look_away_that_is_no_interval_is_a_clear_error(straight, interval) -> None:
    @dataclass
    class Odd(Straight):
        def distraction_interval(self):  # type: ignore[no-untyped-def, override]
            return interval

    for text in _errors_before_and_in_the_study("odd", Odd):
        assert "Odd.distraction_interval() returned" in text
        assert "must be None (no look away) or (start, end)" in text


def test_aa_sweep_dry_run_warns_of_a_kind_looking_along_another_axis(tmp_path) -> None:
    """A sweep's dry run tries its kinds too: the mistake shows before hours of trials."""
    pytest.importorskip("mujoco")
    (tmp_path / "webxr_ops.py").write_text(WEBXR_OPS.format(q=MINUS_Z_FORWARD.tolist()))
    (tmp_path / "spec.toml").write_text(
        '[base.study]\nsubjects = 2\ntrials = 2\nmodes = ["D"]\n'
        '[grid]\noperator = ["webxr_head", "glance"]\nseed = [1, 2]\n'
    )
    done = _aa("sweep", "spec.toml", "--out", "o", "--dry-run", "--import", "webxr_ops.py",
               cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "4 points" in done.stdout
    warned = [line for line in done.stderr.splitlines() if "warning" in line]
    assert len(warned) == 1 and "aa sweep: warning: operator kind 'webxr_head'" in warned[0]
    assert not (tmp_path / "o").exists()


def _study_of_one_kind(
    kind: str, cls: type, folder: Path, figures: bool, distractor_probability: float = 1.0
) -> list[dict]:
    """The rows of trials.csv of a study of four trials of ``cls`` alone (distracted, by
    default), thesis preset, written to ``folder``."""
    pytest.importorskip("mujoco")
    from adaptive_autonomy.study.experiment import run_experiment
    from adaptive_autonomy.textfiles import csv_dicts, read_text

    with registry_restored():
        register_kind(kind, cls)
        cfg = StudyConfig(subjects=1, trials=4, operators=(kind,), calibrate=False,
                          recommended=False, seed=3,
                          distractor_probability=distractor_probability)  # fmt: skip
        run_experiment(cfg, folder, jobs=1, figures=figures)
    return [r for _, r in csv_dicts(read_text(folder / "trials.csv"))[1]]


@dataclass
class NumpyScalars(Straight):
    """Straight, stamping its samples and its look away with numpy's floats and its
    buttons with numpy's bools, as an operator written with numpy throughout does."""

    def distraction_interval(self):  # type: ignore[no-untyped-def, override]
        away = super().distraction_interval()
        return None if away is None else (np.float64(away[0]), np.float64(away[1]))

    def sample(self, t: float, robot: RobotState) -> Sample:
        s = super().sample(t, robot)
        return Sample(np.float64(t), s.head, s.proxy, np.bool_(s.tracking),  # type: ignore[arg-type]
                      np.bool_(s.gripper_closed))  # fmt: skip


def test_numpy_scalars_from_an_operator_reach_the_tables_as_numbers(tmp_path) -> None:
    """numpy 2 writes np.float64(1.5) as its text: once in trials.csv's look away and
    detection time, and the study could not read its own table back."""
    rows = _study_of_one_kind("numpy_scalars", NumpyScalars, tmp_path, figures=False)
    assert rows and all(r["distraction_start_s"] for r in rows)
    for r in rows:
        for name in ("distraction_start_s", "distraction_end_s", "bell_to_alpha_drop_s"):
            assert "np." not in r[name]
            if r[name]:
                float(r[name])


@dataclass
class NeverBack(Straight):
    """Straight, but once it looks away it never looks back (the protocol allows an
    end of inf)."""

    def distraction_interval(self):  # type: ignore[no-untyped-def, override]
        away = super().distraction_interval()
        return None if away is None else (away[0], math.inf)


def test_a_look_away_that_never_ends_reaches_the_report(tmp_path) -> None:
    """trials.csv writes its end, inf, as an empty cell: the report's figure of alpha
    over time read it as a number and crashed after every trial had run."""
    pytest.importorskip("matplotlib")
    rows = _study_of_one_kind("never_back", NeverBack, tmp_path, figures=True)
    assert rows and all(r["distraction_start_s"] and r["distraction_end_s"] == "" for r in rows)
    assert (tmp_path / "alpha_traces.png").stat().st_size > 0
    assert "alpha_traces.png" in (tmp_path / "report.html").read_text()


@dataclass
class OnItsOwn(Straight):
    """Straight, and it looks away on its own for half a second in every trial, bell or
    none (it looks at the hand all the same: the times are what is tested)."""

    def distraction_interval(self):  # type: ignore[no-untyped-def, override]
        return (1.0, 1.5)

    def sample(self, t: float, robot: RobotState) -> Sample:
        hand = self._start + min(t / self.straight_s, 1.0) * (self._cup - self._start)
        head = Pose(HEAD, look_rotation(hand - HEAD))
        proxy = Pose(hand, look_rotation(self._cup - self._start + 1e-9))
        return Sample(t, head, proxy, True, t >= self.straight_s)


def test_a_look_away_without_the_bell_is_in_its_row_as_its_samples_say(tmp_path) -> None:
    """The samples of a trial without the bell were labelled away while the operator
    said it looked away, and its row kept no interval: the two disagreed."""
    import numpy as np

    rows = _study_of_one_kind("on_its_own", OnItsOwn, tmp_path, figures=False,
                              distractor_probability=0.0)  # fmt: skip
    assert rows and all(r["distractor"] == "0" for r in rows)
    assert all((r["distraction_start_s"], r["distraction_end_s"]) == ("1.0", "1.5") for r in rows)
    text = (tmp_path / "samples.csv").read_text().splitlines()
    t, away = (np.array([float(line.split(",")[k]) for line in text[1:]]) for k in (4, 8))
    assert np.array_equal(away == 1, (t >= 1.0) & (t < 1.5))
