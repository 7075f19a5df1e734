from __future__ import annotations

import numpy as np
import pytest

from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.geometry import Pose
from adaptive_autonomy.inference import HeadHandInference
from adaptive_autonomy.pipeline import Command, Mode
from adaptive_autonomy.sim import CellConfig
from adaptive_autonomy.sim.render import decode_png, encode_png, write_png

FORWARD = np.array([1.0, 0.0, 0.0, 0.0])  # TCP +x along world +x, fingers open along y


def _go(cell, target, speed=1.0, closed=False, seconds=4.0, tol=0.003):
    for _ in range(int(seconds / cell.dt)):
        cell.step_toward(target, FORWARD, speed, closed)
        if np.linalg.norm(cell.tcp_position() - target) < tol:
            break


def test_reset_places_a_reachable_cup_from_the_seed(cell):
    cfg = CellConfig()
    seen = []
    for seed in range(10):
        s = cell.reset(seed)
        r = np.linalg.norm(s.cup.position[:2])
        angle = np.arctan2(s.cup.position[1], s.cup.position[0])
        assert cfg.cup_radius_range[0] <= r <= cfg.cup_radius_range[1]
        assert cfg.cup_angle_range[0] <= angle <= cfg.cup_angle_range[1]
        assert s.cup.position[2] == pytest.approx(cfg.scene.cup_half_height)
        seen.append(s.cup.position.copy())
    np.testing.assert_array_equal(cell.reset(3).cup.position, seen[3])
    assert len({tuple(p) for p in seen}) == 10


def test_state_reports_what_the_thesis_simulator_published(cell):
    s = cell.state()
    assert isinstance(s.gripper, Pose) and isinstance(s.cup, Pose)
    assert s.q.shape == (6,) and s.qd.shape == (6,)
    np.testing.assert_allclose(s.gripper.position, [0.5, 0.0, 0.35], atol=1e-3)
    assert not s.grasped and not s.success
    robot = s.robot_state()
    assert robot.cups[0] is s.cup


def test_success_when_the_tcp_is_within_3cm_of_the_grasp_point(cell):
    cup = cell.place_cup(np.array([0.7, 0.0, 0.06])).cup.position
    _go(cell, cup + np.array([-0.05, 0.0, 0.0]), tol=0.002)
    assert not cell.success()
    _go(cell, cup + np.array([-0.02, 0.0, 0.0]), tol=0.002)
    assert cell.success() and cell.state().success


def test_closing_on_the_cup_and_lifting_raises_it(cell):
    cup = cell.place_cup(np.array([0.7, 0.0, 0.06])).cup.position.copy()
    _go(cell, cup + np.array([-0.15, 0.0, 0.0]))  # in front of it, open
    _go(cell, cup, speed=0.3)  # slide the open fingers around it
    for _ in range(int(0.6 / cell.dt)):  # close
        cell.step_toward(cup, FORWARD, 1.0, True)
    state = cell.state()
    assert state.grasped
    assert state.opening < 0.045  # stopped by the cup, not closed to 0
    _go(cell, cup + np.array([0.0, 0.0, 0.2]), speed=0.5, closed=True, tol=0.005)
    for _ in range(100):
        cell.step_toward(cup + np.array([0.0, 0.0, 0.2]), FORWARD, 0.5, True)
    lifted = cell.state().cup.position
    assert lifted[2] > cup[2] + 0.15
    assert cell.state().grasped


def test_a_pipeline_command_drives_the_cell(cell):
    target = Pose((0.6, -0.2, 0.3), FORWARD)
    est = HeadHandInference().last
    cmd = Command(0.0, Mode.TELEOPERATION, target, 1.0, False, est)
    for _ in range(1500):
        cell.step(cmd)
    assert np.linalg.norm(cell.tcp_position() - target.position) < 0.005


def test_markers(cell):
    cell.set_marker("proxy", Pose((0.3, 0.1, 0.5)))
    cell.set_marker("rubber_target", np.array([0.2, 0.2, 0.2]))
    cell.set_marker("head", Pose((np.nan, 0, 0)))  # ignored, not NaN in the scene
    m, d = cell.model, cell.data
    np.testing.assert_allclose(d.mocap_pos[m.body_mocapid[m.body("proxy").id]], [0.3, 0.1, 0.5])
    assert np.all(np.isfinite(d.mocap_pos))
    cell.set_marker("proxy", None)
    assert d.mocap_pos[m.body_mocapid[m.body("proxy").id]][2] < 0
    with pytest.raises(ConfigError, match="available markers"):
        cell.set_marker("nose", None)


def test_rendering_writes_a_non_blank_png_of_the_expected_size(cell, tmp_path):
    cell.set_marker("proxy", Pose((0.5, 0.0, 0.4)))
    img = cell.render("front", 320, 240)
    assert img.shape == (240, 320, 3) and img.dtype == np.uint8
    path = write_png(tmp_path / "cell.png", img)
    back = decode_png(path.read_bytes())
    np.testing.assert_array_equal(back, img)
    assert back.std() > 10 and len(np.unique(back.reshape(-1, 3), axis=0)) > 50
    other = cell.render("top", 160, 120)
    assert other.shape == (120, 160, 3) and not np.array_equal(other.mean(), img.mean())
    with pytest.raises(ConfigError, match="available cameras"):
        cell.render("ceiling")


def test_png_encoder_round_trip():
    img = np.random.default_rng(0).integers(0, 256, size=(7, 5, 3), dtype=np.uint8)
    assert decode_png(encode_png(img)).tolist() == img.tolist()


def test_follow_holds_without_a_target_and_moves_with_one(cell):
    q0 = cell.data.qpos[cell.controller.qadr].copy()
    for _ in range(250):
        cell.follow(None, 1.0)
    assert np.max(np.abs(cell.data.qpos[cell.controller.qadr] - q0)) < 1e-9
    target = Pose((0.6, 0.1, 0.3), FORWARD)
    for _ in range(1500):
        cell.follow(target, 1.0)
    assert np.linalg.norm(cell.tcp_position() - target.position) < 0.005


def test_several_cups_stand_apart_and_the_first_is_the_single_cup_case():
    from adaptive_autonomy.errors import ConfigError
    from adaptive_autonomy.sim import Cell, CellConfig
    from adaptive_autonomy.sim.scene import SceneConfig

    three = Cell(CellConfig(scene=SceneConfig(cups=3)))
    one = Cell()
    for seed in range(5):
        st = three.reset(seed)
        assert len(st.cups) == 3 and len(st.robot_state().cups) == 3
        np.testing.assert_array_equal(st.cups[0].position, one.reset(seed).cup.position)
        xy = np.array([c.position[:2] for c in st.cups])
        gaps = [np.linalg.norm(xy[i] - xy[j]) for i in range(3) for j in range(i + 1, 3)]
        assert min(gaps) >= three.config.cup_separation
        r = np.linalg.norm(xy, axis=1)
        assert np.all((r >= 0.55 - 1e-9) & (r <= 0.9 + 1e-9))
    for _ in range(200):  # they stand still on the table
        three.step_toward(three.tcp_position().copy(), three.tcp_pose().wxyz, 0.0, False)
    after = three.state().cups
    np.testing.assert_allclose(
        [c.position for c in after], [c.position for c in st.cups], atol=1e-3
    )
    with pytest.raises(ConfigError, match="cups"):
        SceneConfig(cups=4)


def test_the_robot_state_is_read_fresh_after_steps_and_resets(cell):
    """The poses come through views made once: they must show the data as it is now."""
    import mujoco

    def fresh():
        d = cell.data
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, d.site_xmat[mujoco.mj_name2id(cell.model, 6, "tcp")])
        return d.site_xpos[mujoco.mj_name2id(cell.model, 6, "tcp")].tolist() + q.tolist()

    for seed in (1, 2):
        state = cell.reset(seed)
        robot = cell.robot_state()
        assert robot.cups[0].position.tolist() == state.cup.position.tolist()
        above = state.cup.position + np.array([0.0, 0.0, 0.2])
        for _ in range(30):
            cell.step_toward(above, (1, 0, 0, 0), 1.0, False)
        now = cell.robot_state()
        assert [*now.gripper.position.tolist(), *now.gripper.wxyz.tolist()] == fresh()
        assert np.linalg.norm(now.gripper.position - robot.gripper.position) > 0.01  # it moved
        assert not now.gripper.position.flags.writeable  # a copy, frozen, not the view


def test_the_table_collides_as_a_plane_or_as_its_box():
    """By default the table's top is a plane (cheaper contacts; a cup past the edge stays
    at the table's height); with table="box" a cup placed past the edge falls."""
    from adaptive_autonomy.sim import Cell
    from adaptive_autonomy.sim.scene import SceneConfig

    heights = {}
    for table in ("plane", "box"):
        cell = Cell(CellConfig(scene=SceneConfig(table=table)))
        assert cell.config.scene.table == table
        st = cell.reset(0)
        on_table = st.cup.position.copy()
        for _ in range(50):  # on the table both stand still
            cell.step_toward(cell.tcp_position().copy(), cell.tcp_pose().wxyz, 0.0, False)
        np.testing.assert_allclose(cell.state().cup.position, on_table, atol=1e-3)
        cell.place_cup(np.array([1.5, 0.0, on_table[2]]))  # past the edge (x <= 1.3)
        for _ in range(60):
            cell.step_toward(cell.tcp_position().copy(), cell.tcp_pose().wxyz, 0.0, False)
        heights[table] = float(cell.state().cup.position[2])
        cell.close()
    assert heights["plane"] == pytest.approx(on_table[2], abs=1e-3)
    assert heights["box"] < on_table[2] - 0.3  # it fell
    with pytest.raises(ConfigError, match="table"):
        SceneConfig(table="glass")
