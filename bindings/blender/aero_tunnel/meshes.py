"""Reading triangles from Blender objects and building voxel meshes coloured by a field."""

import bpy
import numpy as np

from . import coords

# A small perceptual ramp (dark purple → orange → yellow) for the collision heat map.
_RAMP = np.array(
    [
        [0.001, 0.000, 0.014],
        [0.258, 0.039, 0.406],
        [0.578, 0.148, 0.404],
        [0.865, 0.316, 0.226],
        [0.988, 0.645, 0.040],
        [0.988, 0.998, 0.645],
    ]
)


def colour_map(values: np.ndarray) -> np.ndarray:
    """Values scaled to 0..1 by their maximum → RGBA colours (n, 4)."""
    v = np.asarray(values, dtype=np.float64)
    top = v.max() if v.size and v.max() > 0 else 1.0
    t = np.clip(v / top, 0.0, 1.0) * (len(_RAMP) - 1)
    k = np.minimum(t.astype(int), len(_RAMP) - 2)
    frac = (t - k)[:, None]
    rgb = _RAMP[k] * (1 - frac) + _RAMP[k + 1] * frac
    return np.concatenate([rgb, np.ones((len(v), 1))], axis=1)


def evaluated_triangles(obj, depsgraph):
    """World-space vertices (n, 3) and triangle indices (m, 3) of an object's evaluated mesh
    (modifiers applied)."""
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        mesh.calc_loop_triangles()
        n = len(mesh.vertices)
        co = np.empty(n * 3, dtype=np.float32)
        mesh.vertices.foreach_get("co", co)
        co = co.reshape(n, 3).astype(np.float64)
        m = len(mesh.loop_triangles)
        tris = np.empty(m * 3, dtype=np.int32)
        mesh.loop_triangles.foreach_get("vertices", tris)
        world = np.array(evaluated.matrix_world, dtype=np.float64)
        co = co @ world[:3, :3].T + world[:3, 3]
        return co.astype(np.float32), tris.reshape(m, 3).astype(np.uint32)
    finally:
        evaluated.to_mesh_clear()


def voxel_mesh(name, heights, voxel_size, forward, field=None, origin=(0.0, 0.0, 0.0)):
    """A mesh object with one box per column of positive height (`heights` `[ny][nx]`, m).

    With `field` (`[ny][nx]`), faces are coloured by it through a colour attribute "heat" and a
    material that shows it. Returns the new object (linked to the scene collection).
    """
    heights = np.asarray(heights, dtype=np.float64)
    ny, nx = heights.shape
    jj, ii = np.nonzero(heights > 0)
    corners = np.array(
        [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
        dtype=np.float64,
    )
    faces = np.array(
        [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
    )
    count = len(ii)
    verts = np.empty((count * 8, 3))
    for k in range(count):
        i, j = ii[k], jj[k]
        box = corners * np.array([voxel_size, voxel_size, heights[j, i]])
        box[:, 0] += i * voxel_size
        box[:, 1] += j * voxel_size
        verts[8 * k : 8 * k + 8] = box
    verts = coords.to_blender(verts, forward) + np.asarray(origin)
    polys = (faces[None, :, :] + 8 * np.arange(count)[:, None, None]).reshape(-1, 4)
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts.tolist(), [], polys.tolist())
    mesh.update()
    if field is not None:
        values = np.asarray(field, dtype=np.float64)[jj, ii]
        colours = np.repeat(colour_map(values), 6 * 4, axis=0)  # 6 faces × 4 corners
        attr = mesh.color_attributes.new("heat", "FLOAT_COLOR", "CORNER")
        attr.data.foreach_set("color", colours.astype(np.float32).ravel())
        mesh.color_attributes.active_color = attr
        mesh.materials.append(_heat_material())
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _heat_material():
    mat = bpy.data.materials.get("Aero Heat Map")
    if mat is not None:
        return mat
    mat = bpy.data.materials.new("Aero Heat Map")
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    attr = nodes.new("ShaderNodeAttribute")
    attr.attribute_name = "heat"
    bsdf = nodes.get("Principled BSDF")
    if bsdf is not None:
        mat.node_tree.links.new(attr.outputs["Color"], bsdf.inputs["Base Color"])
    return mat
