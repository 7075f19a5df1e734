"""The autonomy side and the arbitration: goal posteriors, confidences, blend, speed
policy, helpfulness and friendliness, and mode S of the pipeline."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from adaptive_autonomy import Pose
from adaptive_autonomy.arbitration import (
    SpeedPolicy,
    blend,
    friendliness,
    helpfulness,
    slerp,
)
from adaptive_autonomy.autonomy import (
    AmnesicPredictor,
    AutonomyConfig,
    AutonomyInference,
    Goal,
    MemoryPredictor,
    cost_to_go,
    cup_goal,
)
from adaptive_autonomy.config import InferenceConfig
from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.pipeline import Pipeline, RobotState, Sample
from adaptive_autonomy.quaternion import look_rotation
from adaptive_autonomy.stages import AutonomyStage

from .conftest import assert_same_but_libm


def _goals(*points: tuple[float, float, float]) -> list[Goal]:
    return [Goal(f"g{i}", Pose(p)) for i, p in enumerate(points)]


def _line(a, b, n):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return [a + (b - a) * k / (n - 1) for k in range(n)]


coord = st.floats(-2.0, 2.0, allow_nan=False)
point = st.tuples(coord, coord, coord)


@given(
    goals=st.lists(point, min_size=1, max_size=4),
    path=st.lists(point, min_size=1, max_size=30),
    predictor=st.sampled_from(["memory", "amnesic"]),
    rationality=st.floats(0.1, 200.0),
    nominal=point,
    user_alpha=st.floats(0.0, 1.0),
)
def test_posteriors_sum_to_one_and_stay_in_bounds(
    goals, path, predictor, rationality, nominal, user_alpha
):
    cfg = AutonomyConfig(predictor=predictor, rationality=rationality)
    inf = AutonomyInference(cfg)
    inf.reset(_goals(*goals), path[0])
    for x in path:
        est = inf.update(0.0, x, x, nominal=nominal, user_alpha=user_alpha)
        assert est is not None
        p = est.probabilities
        assert p.shape == (len(goals),) and np.all(np.isfinite(p))
        assert math.isclose(float(p.sum()), 1.0, rel_tol=0, abs_tol=1e-12)
        if len(goals) > 1:
            assert np.all(p > 0.0) and np.all(p <= cfg.max_probability + 1e-12)
        for v in (est.conf_in, est.conf_au, est.alpha):
            assert 0.0 <= v <= 1.0


def test_on_a_straight_reach_the_memory_posterior_converges_to_the_goal():
    goals = _goals((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.7, -0.7, 0.0))
    pred = MemoryPredictor(AutonomyConfig())
    pred.reset(goals, np.zeros(3))
    history = [pred.update(x) for x in _line((0, 0, 0), (1.0, 0.0, 0.0), 50)]
    top = [float(p[0]) for p in history]
    assert top[-1] == pytest.approx(0.99)  # clipped at the cap
    assert all(b >= a - 1e-12 for a, b in itertools.pairwise(top))  # never doubts
    assert int(np.argmax(history[10])) == 0  # and knows early


def test_memory_and_amnesic_behave_as_their_definitions_say():
    # S at the origin; goal B straight ahead and far, goal A off to the side and near.
    # The operator heads straight for B and stops abreast of A: nearest is A, but the
    # path so far is efficient only toward B.
    start = np.zeros(3)
    a, b = (0.8, 0.3, 0.0), (2.0, 0.0, 0.0)
    goals = _goals(a, b)
    path = _line(start, (0.8, 0.0, 0.0), 20)
    cfg = AutonomyConfig(rationality=2.0, amnesic_scale=0.5)  # no clipping on this path
    memory, amnesic = MemoryPredictor(cfg), AmnesicPredictor(cfg)
    memory.reset(goals, start)
    amnesic.reset(goals, start)
    for x in path:
        pm, pa = memory.update(x), amnesic.update(x)
    u = path[-1]
    g = np.array([a, b])
    # Memory-based, closed form: the path cost C cancels; P(g) ∝ exp(-beta (V_g(U) - V_g(S))).
    progress = -2.0 * (np.linalg.norm(g - u, axis=1) - np.linalg.norm(g - start, axis=1))
    expected_m = np.exp(progress - progress.max())
    np.testing.assert_allclose(pm, expected_m / expected_m.sum(), atol=1e-12)
    # Amnesic: a softmax of -distance / scale from the current position only.
    near = -np.linalg.norm(g - u, axis=1) / 0.5
    expected_a = np.exp(near - near.max())
    np.testing.assert_allclose(pa, expected_a / expected_a.sum(), atol=1e-12)
    assert int(np.argmax(pm)) == 1 and int(np.argmax(pa)) == 0  # B by the path, A by nearness


def test_after_a_turn_memory_follows_the_heading_amnesic_the_position():
    # First toward A, then a turn toward B. By definition the memory-based posterior moves
    # with the progress of each step (from its clipped 0.99 on A), the amnesic one only
    # with where the hand is: it flips when the hand is nearer B than A.
    start = np.zeros(3)
    a, b = np.array([1.0, 0.0, 0.0]), np.array([0.6, 0.8, 0.0])
    goals = _goals(tuple(a), tuple(b))
    beta = 20.0
    cfg = AutonomyConfig(rationality=beta, amnesic_scale=0.1)
    memory, amnesic = MemoryPredictor(cfg), AmnesicPredictor(cfg)
    memory.reset(goals, start)
    amnesic.reset(goals, start)
    for x in _line(start, (0.7, 0.0, 0.0), 30):
        pm, pa = memory.update(x), amnesic.update(x)
    assert pm[0] == pytest.approx(0.99) and int(np.argmax(pa)) == 0
    second = _line((0.7, 0.0, 0.0), b, 40)[1:]
    flips: dict[str, int] = {}
    for k, x in enumerate(second):
        pm, pa = memory.update(x), amnesic.update(x)
        for name, p in (("memory", pm), ("amnesic", pa)):
            if name not in flips and int(np.argmax(p)) == 1:
                flips[name] = k
    # By hand: the log-odds of A over B start at log(99) and change by
    # -beta (dV_A - dV_B) per step (the path cost is the same for both and cancels).
    lo, prev, expected_memory = math.log(99.0), np.array([0.7, 0.0, 0.0]), None
    for k, x in enumerate(second):
        dva = np.linalg.norm(x - a) - np.linalg.norm(prev - a)
        dvb = np.linalg.norm(x - b) - np.linalg.norm(prev - b)
        lo = min(lo - beta * (dva - dvb), math.log(99.0))
        prev = x
        if lo < 0:
            expected_memory = k
            break
    expected_amnesic = next(
        k for k, x in enumerate(second) if np.linalg.norm(x - b) < np.linalg.norm(x - a)
    )
    assert flips == {"memory": expected_memory, "amnesic": expected_amnesic}
    assert 0 < flips["memory"] < flips["amnesic"]  # the heading shows before the position


def test_huber_cost_is_quadratic_near_and_linear_far():
    cfg = AutonomyConfig(cost="huber", huber_delta=0.1)
    d = np.array([0.0, 0.05, 0.1, 0.5])
    np.testing.assert_allclose(cost_to_go(d, cfg), [0.0, 0.0125, 0.05, 0.45])
    np.testing.assert_allclose(cost_to_go(d, AutonomyConfig()), d)


def test_the_combined_alpha_is_bell_shaped_over_a_reach():
    goals = _goals((1.0, 0.0, 0.0), (1.0, 0.6, 0.0))
    inf = AutonomyInference(AutonomyConfig(fuse_head_hand=False))
    inf.reset(goals, np.zeros(3))
    alphas = []
    for x in _line((0, 0, 0), (1.0, 0.0, 0.0), 60):
        est = inf.update(0.0, x, x, nominal=x)  # the gripper and the nominal target follow
        assert est is not None
        alphas.append(est.alpha)
    peak = int(np.argmax(alphas))
    assert alphas[0] < 0.05 and alphas[-1] < 0.05  # low at the start and at the end
    assert max(alphas) > 0.5 and 5 < peak < 55  # high mid-reach


def test_fusing_the_head_hand_target_moves_the_posterior_toward_it():
    goals = _goals((1.0, 0.3, 0.0), (1.0, -0.3, 0.0))
    plain = AutonomyInference(AutonomyConfig(fuse_head_hand=False))
    fused = AutonomyInference(AutonomyConfig())
    for inf in (plain, fused):
        inf.reset(goals, np.zeros(3))
    x = np.array([0.3, 0.0, 0.0])  # the hand says nothing yet
    p0 = plain.update(0.0, x, x, nominal=(1.0, -0.3, 0.0), user_alpha=1.0)
    p1 = fused.update(0.0, x, x, nominal=(1.0, -0.3, 0.0), user_alpha=1.0)
    assert p0 is not None and p1 is not None
    assert p0.probabilities[1] == pytest.approx(0.5)
    assert p1.probabilities[1] > 0.9
    p2 = fused.update(0.0, x, x, nominal=(1.0, -0.3, 0.0), user_alpha=0.0)  # no trust
    assert p2 is not None and p2.probabilities[1] == pytest.approx(0.5)


def test_bad_input_leaves_the_estimate_and_bad_options_are_refused():
    inf = AutonomyInference()
    assert inf.update(0.0, (0, 0, 0), (0, 0, 0)) is None  # no goals
    inf.reset(_goals((1, 0, 0)), np.zeros(3))
    assert inf.update(0.0, (np.nan, 0, 0), (0, 0, 0)) is None
    est = inf.update(0.0, (0.5, 0, 0), (0.5, 0, 0), nominal=(np.inf, 0, 0), user_alpha=np.nan)
    assert est is not None and math.isfinite(est.alpha)
    for bad in ({"predictor": "psychic"}, {"cost": "x"}, {"rationality": 0.0},
                {"max_probability": 1.0}, {"fusion_sigma": math.inf}):  # fmt: skip
        with pytest.raises(ConfigError):
            AutonomyConfig(**bad)


# -- arbitration -----------------------------------------------------------------------


def test_blend_is_the_user_at_0_the_autonomy_at_1_and_linear_between():
    x = Pose((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
    y = Pose((1.0, 2.0, 0.0), look_rotation((0.0, 1.0, 0.0)))  # 90 degrees about z
    assert blend(x, y, 0.0) is x and blend(x, y, 1.0) is y
    assert blend(x, y, math.nan) is x and blend(x, y, 7.0) is y
    m = blend(x, y, 0.25)
    np.testing.assert_allclose(m.position, [0.25, 0.5, 0.0])
    half = math.radians(22.5) / 2  # a quarter of the way round: 22.5 degrees
    np.testing.assert_allclose(m.wxyz, [math.cos(half), 0, 0, math.sin(half)], atol=1e-12)
    np.testing.assert_allclose(slerp(y.wxyz, -y.wxyz, 0.5), y.wxyz, atol=1e-12)  # short way


def test_the_speed_policy_follows_the_user_alone():
    pol = SpeedPolicy(low=0.3, high=0.8)
    assert pol.speed(0.0) == 0.0 and pol.speed(0.3) == 0.0 and pol.speed(math.nan) == 0.0
    assert pol.speed(0.55) == pytest.approx(0.5) and pol.speed(0.8) == 1.0
    speeds = [pol.speed(a) for a in np.linspace(0, 1, 101)]
    assert all(b >= a for a, b in itertools.pairwise(speeds))
    with pytest.raises(ConfigError):
        SpeedPolicy(low=0.9, high=0.5)


def test_helpfulness_and_friendliness_on_hand_computed_cases():
    grip = np.zeros(3)
    # The autonomy heads straight for the true goal: helpfulness = alpha.
    assert helpfulness(0.6, (1, 0, 0), grip, (2, 0, 0)) == pytest.approx(0.6)
    # At 60 degrees off: alpha * cos 60.
    off = (math.cos(math.radians(60)), math.sin(math.radians(60)), 0)
    assert helpfulness(0.5, off, grip, (1, 0, 0)) == pytest.approx(0.25)
    assert helpfulness(1.0, (-1, 0, 0), grip, (1, 0, 0)) == pytest.approx(-1.0)
    assert helpfulness(1.0, grip, grip, (1, 0, 0)) == 0.0
    # Friendliness: the cosine between the human's and the final command.
    assert friendliness((1, 0, 0), (3, 0, 0), grip) == pytest.approx(1.0)
    assert friendliness((1, 0, 0), (0, 2, 0), grip) == pytest.approx(0.0, abs=1e-12)
    assert friendliness((1, 1, 0), (1, 0, 0), grip) == pytest.approx(math.sqrt(0.5))
    assert friendliness(grip, (1, 0, 0), grip) == 1.0


HEAD = Pose((-0.3, -0.7, 0.85), look_rotation((1.0, 0.7, -0.75)))


def _robot(cups):
    return RobotState(0.0, Pose((0.5, 0.0, 0.35)), tuple(Pose(c) for c in cups))


def test_mode_s_pulls_toward_the_goal_and_low_user_alpha_stops_the_robot():
    cup = (1.0, 0.0, 0.05)
    robot = _robot([cup])
    head = Pose(HEAD.position, look_rotation(np.asarray(cup) - HEAD.position))
    shared = Pipeline("S")
    inference = Pipeline("I")
    proxy = Pose((0.6, 0.0, 0.3), look_rotation(np.asarray(cup) - (0.6, 0.0, 0.3)))
    for k in range(30):
        t = k / 90
        s_cmd = shared.step(Sample(t, head, proxy), robot)
        i_cmd = inference.step(Sample(t, head, proxy), robot)
    assert s_cmd.shared is not None and s_cmd.shared.auto is not None
    d_s = np.linalg.norm(s_cmd.target.position - cup)
    d_i = np.linalg.norm(i_cmd.target.position - cup)
    assert d_s < d_i  # the autonomy brings the target nearer the cup
    assert s_cmd.speed == 1.0  # a confident operator: full speed
    # The operator looks away: user alpha falls, and the robot stops, whatever the
    # autonomy's alpha.
    low = Pipeline("S", config=InferenceConfig(distance_scale=0.1, sigma_scale=0.1, rays=True))
    away = Pose(HEAD.position, look_rotation((-1.0, -1.0, 0.3)))
    for k in range(30):
        cmd = low.step(Sample(k / 90, away, proxy), robot)
    assert cmd.user.alpha < 0.3
    assert cmd.speed == 0.0 and cmd.holds
    assert cmd.shared.auto is not None and cmd.shared.auto.alpha > 0.0


def test_shared_autonomy_without_goals_is_the_user_side():
    stage = AutonomyStage()
    pipe = Pipeline("S", autonomy=stage)
    proxy = Pose((0.6, 0.0, 0.3), (1.0, 0.0, 0.0, 0.0))
    cmd = pipe.step(Sample(0.0, HEAD, proxy), _robot([]))
    np.testing.assert_array_equal(cmd.target.position, cmd.user.rubber.position)
    assert cmd.shared is not None and cmd.shared.auto is None
    # The episode starts once the scene has cups: they are its goals.
    cmd = pipe.step(Sample(0.1, HEAD, proxy), _robot([(1.0, 0.0, 0.05)]))
    assert cmd.shared.auto is not None and [g.name for g in stage.goals] == ["cup1"]
    pipe.reset()
    assert stage.goals == []


def test_the_autonomy_takes_no_nominal_target_at_zero_user_alpha():
    robot = _robot([(1.0, 0.0, 0.05), (0.0, 1.0, 0.05)])
    proxy = (0.5, 0.5, 0.3, 1.0, 0.0, 0.0, 0.0)
    near_cup2 = (0.0, 0.95, 0.05)
    out = []
    for alpha in (0.0, 1.0):
        stage = AutonomyStage()
        out.append(stage.step(0.0, proxy, near_cup2, alpha, robot.gripper.position, robot.cups))
    blind, seen = out
    assert blind.probabilities[0] == pytest.approx(0.5)  # the proxy alone: undecided
    assert seen.goal == 1 and seen.probabilities[1] > 0.9  # the gaze picks cup 2


def test_a_cup_goal_is_grasped_horizontally_from_the_base():
    g = cup_goal("cup1", Pose((0.0, 0.8, 0.1)))
    np.testing.assert_allclose(g.grasp.forward(), [0.0, 1.0, 0.0], atol=1e-12)
    g0 = cup_goal("cup1", Pose((0.0, 0.0, 0.1)))  # right above the base: any direction
    assert g0.grasp.is_valid()


# -- the plain-float paths are the array forms (to the last bit but libm's) ---------------


def _numpy_memory(goals: np.ndarray, path: list[np.ndarray], cfg: AutonomyConfig) -> list:
    """The memory-based update as it was written with arrays (the reference)."""
    from adaptive_autonomy.autonomy import _normalise_clipped

    n = len(goals)
    logb = np.full(n, -math.log(n))
    x = path[0]
    v = cost_to_go(np.linalg.norm(goals - x, axis=1), cfg)
    out = []
    for y in path[1:]:
        w = cost_to_go(np.linalg.norm(goals - y, axis=1), cfg)
        step = float(np.linalg.norm(y - x))
        logb = logb - cfg.rationality * (step + w - v)
        p = _normalise_clipped(logb, cfg.max_probability)
        logb = np.log(p)
        x, v = y.copy(), w
        out.append(p)
    return out


@pytest.mark.parametrize("cost", ["linear", "huber"])
@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_the_float_predictors_give_the_array_forms_numbers(cost: str, n: int) -> None:
    from adaptive_autonomy.autonomy import _normalise_clipped

    rng = np.random.default_rng(n)
    cfg = AutonomyConfig(cost=cost, rationality=30.0, max_probability=0.9)
    points = rng.uniform(-1, 1, size=(n, 3))
    goals = _goals(*map(tuple, points))
    path = [rng.uniform(-1, 1, 3) * 0.3 + 0.01 * k for k in range(60)]
    memory = MemoryPredictor(cfg)
    memory.reset(goals, path[0])
    amnesic = AmnesicPredictor(cfg)
    amnesic.reset(goals, path[0])
    clipped = 0
    for x, want in zip(path[1:], _numpy_memory(points, path, cfg), strict=True):
        got = memory.update(x)
        assert_same_but_libm(got, want)  # equal floats, not close ones (but libm's)
        clipped += int(np.max(got) == cfg.max_probability)
        d = np.linalg.norm(points - x, axis=1)
        want_a = _normalise_clipped(-d / cfg.amnesic_scale, cfg.max_probability)
        assert_same_but_libm(amnesic.update(x), want_a)
    assert n == 1 or clipped > 0  # the clipping branch ran


def test_the_float_fusion_gives_the_array_forms_numbers() -> None:
    from adaptive_autonomy.autonomy import _normalise_clipped

    rng = np.random.default_rng(3)
    cfg = AutonomyConfig(predictor="amnesic", fusion_sigma=0.2)
    points = rng.uniform(-1, 1, size=(4, 3))
    inf = AutonomyInference(cfg)
    inf.reset(_goals(*map(tuple, points)), np.zeros(3))
    for _ in range(50):
        x, grip, nom = rng.uniform(-1, 1, (3, 3))
        ua = float(rng.uniform(0.05, 1.0))
        est = inf.update(0.0, x, grip, nominal=nom, user_alpha=ua)
        assert est is not None
        p = _normalise_clipped(
            -np.linalg.norm(points - x, axis=1) / cfg.amnesic_scale, cfg.max_probability
        )
        logl = -ua * np.sum((points - nom) ** 2, axis=1) / (2.0 * cfg.fusion_sigma**2)
        p = _normalise_clipped(np.log(p) + logl, cfg.max_probability)
        assert_same_but_libm(est.probabilities, p)
        k = int(np.argmax(p))
        assert est.goal == k
        d_au = float(np.linalg.norm(grip - points[k]))
        assert est.conf_au == 1.0 - math.exp(-0.5 * (d_au / cfg.autonomy_distance) ** 2)
    # A position that is not three finite numbers gives no estimate, never an error.
    assert inf.update(0.0, (np.nan, 0.0, 0.0), np.zeros(3)) is None
    assert inf.update(0.0, (0.0, 0.0), np.zeros(3)) is None


def test_comparing_the_predictors_computes_the_driving_one_once() -> None:
    stage = AutonomyStage(AutonomyConfig(predictor="memory"), compare=True)
    assert stage.others["memory"] is None and stage.others["amnesic"] is not None
    cups = (Pose((0.5, 0.3, 0.1)), Pose((0.5, -0.3, 0.1)))
    alone = AutonomyStage(AutonomyConfig(predictor="amnesic"))
    for k in range(20):
        proxy = (0.2 + 0.01 * k, 0.012 * k, 0.3, 1.0, 0.0, 0.0, 0.0)
        est = stage.step(0.01 * k, proxy, (0.5, 0.3, 0.1), 0.5, (0.2, 0.0, 0.3), cups)
        other = alone.step(0.01 * k, proxy, (0.5, 0.3, 0.1), 0.5, (0.2, 0.0, 0.3), cups)
        assert est is not None and other is not None
        assert list(stage.compared) == ["memory", "amnesic"]
        assert stage.compared == {"memory": est.goal, "amnesic": other.goal}
