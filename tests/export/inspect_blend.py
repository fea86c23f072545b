"""Inspects a .blend that sumie's scene.py saved, in a Blender process of its own, and writes what
it finds as JSON for tests/export.rs to judge (this script only measures; it asserts nothing).

    blender --background --python inspect_blend.py -- BLEND OUT.json EMPTY.png FRAMES
"""

import json
import math
import sys

import bpy
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

blend, out_path, empty_png, frames = sys.argv[sys.argv.index("--") + 1:]
frames = int(frames)
bpy.ops.wm.open_mainfile(filepath=blend)
scene = bpy.context.scene
report = {"frame_start": scene.frame_start, "frame_end": scene.frame_end, "fps": scene.render.fps}


def alpha_at(image, u, v):
    """The image's alpha at a UV, nearest texel (images are packed: pixels read from the file)."""
    w, h = image.size
    x = min(max(int(u * w), 0), w - 1)
    y = min(max(int(v * h), 0), h - 1)
    return PIXELS[image.name][(y * w + x) * 4 + 3]


PIXELS = {}
plants = []
for coll in scene.collection.children:
    anchors = [o for o in coll.objects if o.type == "EMPTY"]
    if not anchors or "sumie_reach_m" not in anchors[0]:
        continue
    anchor = anchors[0]
    origin = anchor.matrix_world.translation
    elements = []
    for obj in coll.objects:
        if obj.type != "MESH":
            continue
        mesh = obj.data
        mat = mesh.materials[0] if mesh.materials else None
        tex = None
        links = {}
        if mat and mat.use_nodes:
            tex = next((n for n in mat.node_tree.nodes if n.type == "TEX_IMAGE"), None)
            for link in mat.node_tree.links:
                links[link.to_socket.name] = link.from_socket.name
        image = tex.image if tex else None
        if image is not None and image.name not in PIXELS:
            PIXELS[image.name] = list(image.pixels)
        goal = obj.vertex_groups.get("goal")
        uv = mesh.uv_layers.active
        vert_uv = {}
        for loop in mesh.loops:
            vert_uv[loop.vertex_index] = tuple(uv.data[loop.index].uv)
        # Half a grid cell in UV, to look for ink around a vertex.
        du = 0.5 / max(len({round(u, 6) for u, _ in vert_uv.values()}) - 1, 1)
        dv = 0.5 / max(len({round(v, 6) for _, v in vert_uv.values()}) - 1, 1)
        verts = []
        for v in mesh.vertices:
            world = obj.matrix_world @ v.co
            local = anchor.matrix_world.inverted() @ world
            # Inked: ink within half a cell of the vertex.
            inked = False
            if image is not None:
                u0, v0 = vert_uv[v.index]
                inked = any(alpha_at(image, u0 + a * du, v0 + b * dv) > 0.5
                            for a in (-1, 0, 1) for b in (-1, 0, 1))
            verts.append({
                "distance": math.hypot(local.x, local.z),
                "weight": goal.weight(v.index) if goal else None,
                "inked": inked,
            })
        sb = next((m for m in obj.modifiers if m.type == "SOFT_BODY"), None)
        elements.append({
            "name": obj.name,
            "parent": obj.parent.name if obj.parent else None,
            "vertices": len(mesh.vertices),
            "faces": len(mesh.polygons),
            "image": image.name if image else None,
            "image_packed": bool(image and image.packed_file),
            "image_channels": image.channels if image else 0,
            "image_alpha_mode": image.alpha_mode if image else None,
            "base_color_from": links.get("Base Color"),
            "alpha_from": links.get("Alpha"),
            "blend_method": getattr(mat, "blend_method", None) if mat else None,
            "backface_culling": mat.use_backface_culling if mat else None,
            "depth": -obj.matrix_world.translation.y,
            "soft_body": sb is not None,
            "goal_group": sb.settings.vertex_group_goal if sb else None,
            "use_goal": sb.settings.use_goal if sb else None,
            "verts": verts,
        })
    plants.append({
        "collection": coll.name,
        "anchor": anchor.name,
        "reach_m": anchor["sumie_reach_m"],
        "height_m": anchor["sumie_height_m"],
        "elements": elements,
    })
report["plants"] = plants

wind = next((o for o in scene.objects if o.field and o.field.type == "WIND"), None)
report["wind"] = None
if wind is not None:
    action = wind.animation_data.action if wind.animation_data else None
    keys = {}
    if action:
        for fc in action.fcurves:
            keys["%s[%d]" % (fc.data_path, fc.array_index)] = [tuple(k.co) for k in fc.keyframe_points]
    report["wind"] = {
        "name": wind.name,
        "action": action.name if action else None,
        "keys": keys,
        "actions": sorted(a.name for a in bpy.data.actions if a.name.startswith("wind.")),
    }
report["camera"] = scene.camera.name if scene.camera else None
report["lights"] = [o.name for o in scene.objects if o.type == "LIGHT"]

# The soft body, frame by frame from the start: the vertex nearest the anchor and the farthest.
meshes = [o for o in scene.objects if o.type == "MESH"]


def world_positions(depsgraph):
    out = {}
    for o in meshes:
        ev = o.evaluated_get(depsgraph)
        m = ev.to_mesh()
        out[o.name] = [tuple(ev.matrix_world @ v.co) for v in m.vertices]
        ev.to_mesh_clear()
    return out


scene.frame_set(scene.frame_start)
rest = world_positions(bpy.context.evaluated_depsgraph_get())
for f in range(scene.frame_start + 1, frames + 1):
    scene.frame_set(f)
moved = world_positions(bpy.context.evaluated_depsgraph_get())
flat = []
for p in plants:
    for e in p["elements"]:
        for i, v in enumerate(e["verts"]):
            flat.append((v["distance"], math.dist(rest[e["name"]][i], moved[e["name"]][i]), e["name"]))
near, far = min(flat), max(flat)
report["motion"] = {
    "frame": frames,
    "near": {"distance": near[0], "moved": near[1], "element": near[2]},
    "far": {"distance": far[0], "moved": far[1], "element": far[2]},
    "max_moved": max(m for _, m, _ in flat),
}

# Where the plants are in the picture (rest pose), and the same picture without them.
scene.frame_set(scene.frame_start)
xs, ys = [], []
for name, pts in rest.items():
    for p in pts:
        c = world_to_camera_view(scene, scene.camera, Vector(p))
        xs.append(c.x)
        ys.append(c.y)
report["picture_box"] = [min(xs), min(ys), max(xs), max(ys)]
for p in plants:
    bpy.data.collections[p["collection"]].hide_render = True
scene.render.filepath = empty_png
bpy.ops.render.render(write_still=True)
report["resolution"] = [
    scene.render.resolution_x * scene.render.resolution_percentage // 100,
    scene.render.resolution_y * scene.render.resolution_percentage // 100,
]

with open(out_path, "w") as f:
    json.dump(report, f, indent=1)
print("inspect_blend: wrote " + out_path)
