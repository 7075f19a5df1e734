"""The simulated cell in a viser scene: meshes made from the MuJoCo model's own geoms,
one scene frame per moving body, plus the inference's markers.

The arm in the browser is the arm the simulator steps: every geom of the model (but the
marker group and the floor plane) becomes a mesh with the geom's size, local pose and
colour, under a frame that follows its body.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt
import trimesh

from ..geometry import Pose, closest_scalar
from ..inference import UserEstimate
from ..sim.geoms import MARKER_GROUP

FloatArray = npt.NDArray[np.float64]

#: Colours of the console's markers (RGB, 0-255).
COLOURS = {
    "head": (66, 135, 245),
    "proxy": (245, 166, 35),
    "inferred_target": (220, 40, 40),
    "rubber_target": (40, 180, 70),
    "segment": (150, 60, 200),
    "auto_target": (30, 110, 230),
}
#: How far the head and proxy rays are drawn, [m].
RAY_LENGTH = 2.5


def geom_mesh(model: mujoco.MjModel, geom: int) -> trimesh.Trimesh | None:
    """A mesh of one geom in its body's frame, or None for types not drawn (planes)."""
    kind = int(model.geom_type[geom])
    size = model.geom_size[geom]
    g = mujoco.mjtGeom
    mesh: trimesh.Trimesh
    if kind == g.mjGEOM_BOX:
        mesh = trimesh.creation.box(extents=2.0 * size)
    elif kind == g.mjGEOM_SPHERE:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=float(size[0]))
    elif kind == g.mjGEOM_CYLINDER:
        mesh = trimesh.creation.cylinder(radius=float(size[0]), height=2.0 * float(size[1]))
    elif kind == g.mjGEOM_CAPSULE:
        mesh = trimesh.creation.capsule(height=2.0 * float(size[1]), radius=float(size[0]))
    else:
        return None
    transform = np.eye(4)
    transform[:3, :3] = trimesh.transformations.quaternion_matrix(model.geom_quat[geom])[:3, :3]
    transform[:3, 3] = model.geom_pos[geom]
    mesh.apply_transform(transform)
    return mesh


def _rgb(rgba: FloatArray) -> tuple[int, int, int]:
    r, g, b = (round(255 * float(np.clip(c, 0.0, 1.0))) for c in rgba[:3])
    return (r, g, b)


@dataclass
class _Body:
    id: int
    handle: Any


class CellView:
    """The cell drawn in a viser scene (a server's, shared by every client).

    Args:
        scene: ``server.scene`` of a :class:`viser.ViserServer`.
        model: The cell's MuJoCo model.
    """

    def __init__(self, scene: Any, model: mujoco.MjModel):
        self.scene = scene
        self.model = model
        self.bodies: list[_Body] = []
        self.frames = 0  # frames sent
        floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        floor_z = float(model.geom_pos[floor, 2]) if floor >= 0 else 0.0
        scene.add_grid("/floor", width=6.0, height=6.0, position=(0.0, 0.0, floor_z))
        for body in range(model.nbody):
            geoms = [
                gid
                for gid in range(
                    model.body_geomadr[body], model.body_geomadr[body] + model.body_geomnum[body]
                )
                if int(model.geom_group[gid]) != MARKER_GROUP
            ]
            meshes = [(gid, m) for gid in geoms if (m := geom_mesh(model, gid)) is not None]
            if not meshes:
                continue
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or f"body{body}"
            frame = scene.add_frame(f"/cell/{name}", show_axes=False)
            for k, (gid, mesh) in enumerate(meshes):
                rgba = model.geom_rgba[gid]
                mat = int(model.geom_matid[gid])
                if mat >= 0:
                    rgba = model.mat_rgba[mat]
                scene.add_mesh_simple(
                    f"/cell/{name}/g{k}",
                    vertices=np.asarray(mesh.vertices, dtype=np.float32),
                    faces=np.asarray(mesh.faces, dtype=np.uint32),
                    color=_rgb(rgba),
                    opacity=float(rgba[3]) if rgba[3] < 1.0 else None,
                    flat_shading=False,
                )
            self.bodies.append(_Body(body, frame))
        self._markers = _Markers(scene)

    def update(self, xpos: FloatArray, xquat: FloatArray) -> None:
        """Move every body's frame to its pose (``MjData.xpos``, ``xquat`` copies)."""
        self.frames += 1
        for b in self.bodies:
            b.handle.position = xpos[b.id]
            b.handle.wxyz = xquat[b.id]

    def show_estimate(
        self, head: Pose, proxy: Pose, user: UserEstimate, shared: Any = None
    ) -> None:
        """Move the markers: head and proxy rays, their shortest segment, the inferred and
        the rubber target, and in mode S the autonomy's target."""
        self._markers.update(head, proxy, user, shared)

    def show_distractor(self, position: tuple[float, float, float] | None, rgb: Any) -> None:
        """Show the distractor sphere at ``position`` in colour ``rgb``; None hides it."""
        self._markers.distractor(position, rgb)


class _Markers:
    def __init__(self, scene: Any):
        self.scene = scene
        c = COLOURS
        self.head = scene.add_frame("/markers/head", axes_length=0.12, axes_radius=0.006)
        self.proxy = scene.add_frame("/markers/proxy", axes_length=0.1, axes_radius=0.005)
        self.inferred = scene.add_icosphere(
            "/markers/inferred_target", radius=0.025, color=c["inferred_target"]
        )
        self.rubber = scene.add_frame("/markers/rubber_target", axes_length=0.08, axes_radius=0.006)
        self.rubber_ball = scene.add_icosphere(
            "/markers/rubber_target/ball", radius=0.02, color=c["rubber_target"]
        )
        pts = np.zeros((3, 2, 3), dtype=np.float32)
        colours = np.array([[c["head"]] * 2, [c["proxy"]] * 2, [c["segment"]] * 2], dtype=np.uint8)
        self.lines = scene.add_line_segments(
            "/markers/lines", points=pts, colors=colours, thickness=2.5, thickness_units="screen"
        )
        self.auto = scene.add_icosphere(
            "/markers/auto_target",
            radius=0.03,
            color=c["auto_target"],
            opacity=0.6,
            visible=False,
        )
        self.sphere: Any = None

    def update(self, head: Pose, proxy: Pose, user: UserEstimate, shared: Any = None) -> None:
        if not (head.is_valid() and proxy.is_valid()):
            return
        auto = getattr(shared, "auto", None)
        if auto is not None and np.all(np.isfinite(auto.target.position)):
            self.auto.position = auto.target.position
            self.auto.visible = True
        elif self.auto.visible:
            self.auto.visible = False
        self.head.position, self.head.wxyz = head.position, head.wxyz
        self.proxy.position, self.proxy.wxyz = proxy.position, proxy.wxyz
        target = user.target
        if np.all(np.isfinite(target)):
            self.inferred.position = target
        rubber = user.rubber
        if rubber.is_valid():
            self.rubber.position, self.rubber.wxyz = rubber.position, rubber.wxyz
        hf, pf = head.forward(), proxy.forward()
        hp, pp = head.position, proxy.position
        _, _, on_head, on_proxy, _, _ = closest_scalar(
            tuple(hp.tolist()), tuple(hf.tolist()), tuple(pp.tolist()), tuple(pf.tolist())
        )
        pts = np.array(
            [
                [hp, hp + RAY_LENGTH * hf],
                [pp, pp + RAY_LENGTH * pf],
                [on_head, on_proxy],
            ],
            dtype=np.float32,
        )
        if np.all(np.isfinite(pts)):
            self.lines.points = pts

    def distractor(self, position: tuple[float, float, float] | None, rgb: Any) -> None:
        if self.sphere is not None:
            self.sphere.remove()
            self.sphere = None
        if position is not None:
            self.sphere = self.scene.add_icosphere(
                "/distractor", radius=0.12, color=rgb, position=position
            )
