"""Inspects a .blend that sumie's scene.py saved, in a Blender process of its own, and writes what
it finds as JSON for tests/export.rs to judge (this script only measures; it asserts nothing):
the objects, images, goal weights and soft bodies, the wind, the camera and floor, and the
motion FRAMES frames into the wind — per element, how far each part moved (in the world, and
in the plant's own frame, which leans about its anchor) binned along the element's length.

    blender --background --python inspect_blend.py -- BLEND OUT.json FRAMES [POINTS.json]

POINTS.json, {element name: [[x, z], ...]} in the plant's frame at rest, asks how far the inked
vertex nearest each point moved (the same tip under another motion model).
"""

import json
import math
import sys

import bpy

argv = sys.argv[sys.argv.index("--") + 1:]
blend, out_path, frames = argv[:3]
frames = int(frames)
points = json.load(open(argv[3])) if len(argv) > 3 else {}
bpy.ops.wm.open_mainfile(filepath=blend)
scene = bpy.context.scene
wind_start = scene["sumie_wind_start"]
rest_frame = scene["sumie_rest_frame"]
report = {
    "frame_start": scene.frame_start,
    "frame_end": scene.frame_end,
    "fps": scene.render.fps,
    "wind_start": wind_start,
    "rest_frame": rest_frame,
    "replay": list(scene["sumie_replay"]),
    "motion_model": scene["sumie_motion"],
}
BINS = 10

PIXELS = {}


def alpha_at(image, u, v):
    """The image's alpha at a UV, nearest texel (images are packed: pixels read from the file)."""
    w, h = image.size
    x = min(max(int(u * w), 0), w - 1)
    y = min(max(int(v * h), 0), h - 1)
    return PIXELS[image.name][(y * w + x) * 4 + 3]


def node_image(mat, name):
    node = mat.node_tree.nodes.get(name) if mat and mat.use_nodes else None
    return node.image if node is not None else None


plants = []
for coll in scene.collection.children:
    anchors = [o for o in coll.objects if o.type == "EMPTY"]
    if not anchors or "sumie_reach_m" not in anchors[0]:
        continue
    anchor = anchors[0]
    elements = []
    decals = []
    for obj in coll.objects:
        if obj.type != "MESH":
            continue
        mesh = obj.data
        mat = mesh.materials[0] if mesh.materials else None
        image = node_image(mat, "ink")
        timing = node_image(mat, "timing")
        links = {}
        if mat and mat.use_nodes:
            for link in mat.node_tree.links:
                links.setdefault(link.to_node.type + "." + link.to_socket.name,
                                 link.from_node.type + "." + link.from_socket.name)
        if image is not None and image.name not in PIXELS:
            PIXELS[image.name] = list(image.pixels)
        goal = obj.vertex_groups.get("goal")
        uv = mesh.uv_layers.active
        vert_uv = {}
        for loop in mesh.loops:
            vert_uv[loop.vertex_index] = tuple(uv.data[loop.index].uv)
        along_attr = mesh.attributes.get("sumie_along")
        us = sorted({round(u, 6) for u, _ in vert_uv.values()})
        vs = sorted({round(v, 6) for _, v in vert_uv.values()})
        du = 0.5 * min((b - a for a, b in zip(us, us[1:])), default=1.0)
        dv = 0.5 * min((b - a for a, b in zip(vs, vs[1:])), default=1.0)
        verts = []
        for v in mesh.vertices:
            local = anchor.matrix_world.inverted() @ (obj.matrix_world @ v.co)
            inked = False
            if image is not None:
                u0, v0 = vert_uv[v.index]
                inked = any(alpha_at(image, u0 + a * du, v0 + b * dv) > 0.5
                            for a in (-1, 0, 1) for b in (-1, 0, 1))
            w = None
            if goal is not None:
                try:
                    w = goal.weight(v.index)
                except RuntimeError:
                    w = None
            verts.append({
                "distance": math.hypot(local.x, local.z),
                "along": along_attr.data[v.index].value if along_attr else None,
                "weight": w,
                "inked": inked,
            })
        sb = next((m for m in obj.modifiers if m.type == "SOFT_BODY"), None)
        entry = {
            "name": obj.name,
            "parent": obj.parent.name if obj.parent else None,
            "parent_type": obj.parent_type,
            "grows_from": obj.get("sumie_parent", ""),
            "length_m": obj.get("sumie_length_m"),
            "modifiers": [m.type for m in obj.modifiers],
            "vertices": len(mesh.vertices),
            "faces": len(mesh.polygons),
            "image": image.name if image else None,
            "image_size": list(image.size) if image else None,
            "image_packed": bool(image and image.packed_file),
            "image_channels": image.channels if image else 0,
            "image_alpha_mode": image.alpha_mode if image else None,
            "interpolation": mat.node_tree.nodes["ink"].interpolation if image else None,
            "timing": timing.name if timing else None,
            "timing_colorspace": timing.colorspace_settings.name if timing else None,
            "emission_from": links.get("EMISSION.Color"),
            "mix_from": links.get("MIX_SHADER.Fac"),
            "blend_method": getattr(mat, "blend_method", None) if mat else None,
            "backface_culling": mat.use_backface_culling if mat else None,
            "depth": -obj.matrix_world.translation.y,
            "soft_body": sb is not None,
            "goal_group": sb.settings.vertex_group_goal if sb else None,
            "use_goal": sb.settings.use_goal if sb else None,
            "goal_min": sb.settings.goal_min if sb else None,
            "goal_max": sb.settings.goal_max if sb else None,
            "gravity": sb.settings.effector_weights.gravity if sb else None,
            "verts": verts,
        }
        (decals if obj.get("sumie_decal") else elements).append(entry)
    base = None
    if anchor.animation_data and anchor.animation_data.action:
        for fc in anchor.animation_data.action.fcurves:
            if fc.data_path == "rotation_euler" and fc.array_index == 1:
                base = [tuple(k.co) for k in fc.keyframe_points]
    plants.append({
        "collection": coll.name,
        "anchor": anchor.name,
        "reach_m": anchor["sumie_reach_m"],
        "height_m": anchor["sumie_height_m"],
        "base_keys": base,
        "elements": elements,
        "decals": decals,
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
cam = scene.camera
report["camera"] = cam.name if cam else None
report["camera_type"] = cam.data.type if cam else None
report["camera_ortho_scale"] = cam.data.ortho_scale if cam else None
report["resolution"] = [scene.render.resolution_x, scene.render.resolution_y]
report["lights"] = [o.name for o in scene.objects if o.type == "LIGHT"]
floor = bpy.data.objects.get("Floor")
report["floor_z"] = floor.matrix_world.translation.z if floor else None

# The motion: the soft bodies frame by frame from the rest frame to FRAMES into the wind.
moving = [o for o in scene.objects if o.type == "MESH" and any(m.type == "SOFT_BODY" for m in o.modifiers)]
anchor_of = {}
for p in plants:
    for e in p["elements"]:
        anchor_of[e["name"]] = bpy.data.objects[p["anchor"]]


def positions(depsgraph):
    world, plant = {}, {}
    for o in moving:
        ev = o.evaluated_get(depsgraph)
        m = ev.to_mesh()
        inv = anchor_of[o.name].evaluated_get(depsgraph).matrix_world.inverted()
        world[o.name] = [ev.matrix_world @ v.co for v in m.vertices]
        plant[o.name] = [inv @ p for p in world[o.name]]
        ev.to_mesh_clear()
    return world, plant


scene.frame_set(rest_frame)
rest_world, rest_plant = positions(bpy.context.evaluated_depsgraph_get())
lowest = min((p.z for ps in rest_world.values() for p in ps), default=0.0)
end = wind_start - 1 + frames
clearance = math.inf
finite = True
for f in range(rest_frame + 1, end + 1):
    scene.frame_set(f)
    world, _ = positions(bpy.context.evaluated_depsgraph_get())
    for ps in world.values():
        for p in ps:
            if not all(math.isfinite(c) for c in p):
                finite = False
                continue
            if floor is not None:
                clearance = min(clearance, p.z - floor.matrix_world.translation.z)
moved_world, moved_plant = positions(bpy.context.evaluated_depsgraph_get())
report["motion"] = {"frame": end, "wind_frame": frames, "finite": finite,
                    "floor_clearance": None if floor is None else clearance,
                    "lowest_at_rest": lowest}
flat = []
summaries = []
for p in plants:
    for e in p["elements"]:
        name = e["name"]
        if name not in rest_world:
            continue
        dw = [(moved_world[name][i] - rest_world[name][i]).length for i in range(len(e["verts"]))]
        dp = [(moved_plant[name][i] - rest_plant[name][i]).length for i in range(len(e["verts"]))]
        for i, v in enumerate(e["verts"]):
            flat.append((v["distance"], dw[i], name))
        for x, z in points.get(name, []):
            near = min((i for i, v in enumerate(e["verts"]) if v["inked"]),
                       key=lambda i: math.hypot(rest_plant[name][i].x - x, rest_plant[name][i].z - z))
            report.setdefault("points", {}).setdefault(name, []).append({
                "world": dw[near], "plant": dp[near],
                "off_by": math.hypot(rest_plant[name][near].x - x, rest_plant[name][near].z - z),
            })
        inked = [i for i, v in enumerate(e["verts"]) if v["inked"] and v["along"] is not None]
        if not inked:
            continue
        length = max(e["verts"][i]["along"] for i in inked) or 1e-9
        tip = max(inked, key=lambda i: e["verts"][i]["along"])
        start = min(inked, key=lambda i: e["verts"][i]["along"])
        middle = min(inked, key=lambda i: abs(e["verts"][i]["along"] - length / 2))
        sums = [[0.0, 0.0, 0] for _ in range(BINS)]
        for i in inked:
            b = min(int(e["verts"][i]["along"] / length * BINS), BINS - 1)
            sums[b][0] += dp[i]
            sums[b][1] += dw[i]
            sums[b][2] += 1
        summaries.append({
            "name": name,
            "length_m": e["length_m"],
            "tip_world": dw[tip],
            "tip_plant": dp[tip],
            "tip_distance": e["verts"][tip]["distance"],
            "tip_rest": [rest_plant[name][tip].x, rest_plant[name][tip].z],
            "middle_rest": [rest_plant[name][middle].x, rest_plant[name][middle].z],
            "middle_plant": dp[middle],
            "start_plant": dp[start],
            "profile_plant": [s[0] / s[2] if s[2] else None for s in sums],
            "profile_world": [s[1] / s[2] if s[2] else None for s in sums],
            "profile_counts": [s[2] for s in sums],
        })
if flat:
    near, far = min(flat), max(flat)
    report["motion"].update({
        "near": {"distance": near[0], "moved": near[1], "element": near[2]},
        "far": {"distance": far[0], "moved": far[1], "element": far[2]},
        "max_moved": max(m for _, m, _ in flat),
    })
report["motion"]["elements"] = summaries

with open(out_path, "w") as f:
    json.dump(report, f, indent=1)
print("inspect_blend: wrote " + out_path)
