"""The cell's geoms as plain data, for the viewers that draw the cell themselves (the
console's headset page, ``aa view``)."""

from __future__ import annotations

from typing import Any

import mujoco

#: MuJoCo's geom group of the markers (drawn by the viewers themselves, not as geoms).
MARKER_GROUP = 2


def scene_geoms(model: Any) -> list[dict[str, Any]]:
    """The cell's drawn geoms: per geom its body, type, size, local pose and colour (all
    but the markers and the floor plane; the console's pages and ``aa view`` draw them)."""
    g = mujoco.mjtGeom
    kinds = {
        int(g.mjGEOM_BOX): "box",
        int(g.mjGEOM_SPHERE): "sphere",
        int(g.mjGEOM_CYLINDER): "cylinder",
        int(g.mjGEOM_CAPSULE): "capsule",
    }
    out = []
    for gid in range(model.ngeom):
        kind = kinds.get(int(model.geom_type[gid]))
        if kind is None or int(model.geom_group[gid]) == MARKER_GROUP:
            continue
        rgba = model.geom_rgba[gid]
        if int(model.geom_matid[gid]) >= 0:
            rgba = model.mat_rgba[int(model.geom_matid[gid])]
        out.append(
            {
                "body": int(model.geom_bodyid[gid]),
                "type": kind,
                "size": [float(x) for x in model.geom_size[gid]],
                "pos": [float(x) for x in model.geom_pos[gid]],
                "wxyz": [float(x) for x in model.geom_quat[gid]],
                "rgba": [float(x) for x in rgba],
            }
        )
    return out
