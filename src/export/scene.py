"""A sumie plant scene for Blender 3.4 and newer, written by sumie export (or sumie scene compose).

Run it headless to build the scene, save it, render a frame or a preview:

    blender --background --python scene.py -- [--save FILE.blend] [--render FILE.png]
        [--frame N|rest|wind+N] [--wind calm|breeze|gusty|storm] [--replay SPEED|off]
        [--droop N] [--floor on|off] [--motion sumie|paper] [--percent P] [--samples S]
        [--preview DIR]

The scene first paints itself: each element's ink appears where and when the artist laid it
down, revealed per pixel from the session's arrival times (its timing texture) at the replay's
speed. Then the wind rises. Each painted element is a mesh over its ink, textured with the
scan's crop (unlit, so at rest the orthographic front camera sees the painting). A `goal` vertex
group holds its stiffness, a cosine from 1 where it attaches to 0 at its tip measured along the
element itself, and drives a Soft Body; long thin leaves droop under a little gravity. Elements
that grow from another hang from a triangle of its vertices, so a petal rides its stalk, and the
whole plant leans about its anchor with the wind (the living base). A wind force field carries
ready keyframed scenarios (the actions wind.calm, wind.breeze, wind.gusty and wind.storm). A
floor with a contact shadow lies under the plant, and a geometry-nodes modifier keeps every
vertex above it. The textures are read from textures/ next to this file and packed, so a saved
.blend stands alone. Run with a window (`blender FILE.blend --python scene.py`), it adds the
plants to the open file instead of starting from an empty one.
"""

import argparse
import json
import math
import os
import sys
import traceback

import bpy
from mathutils import Matrix

# The scene, as sumie wrote it: the plants, their elements and the wind scenarios.
SCENE = json.loads(r'''__SUMIE_SCENE__''')

HERE = os.path.dirname(os.path.abspath(__file__))

# Soft body settings (sumie's motion). The full goal range: each element is pinned where it
# attaches and its tip is held by its edges alone, so it can fold. Air friction and edge damping
# keep every scenario, storm included, from ringing.
SOFT_BODY = {
    "mass": 1.0,
    "friction": 1.0,
    "goal_min": 0.0,
    "goal_max": 1.0,
    "goal_spring": 0.9,
    "goal_friction": 4.0,
    "pull": 0.9,
    "push": 0.9,
    "damping": 5.0,
    "bend": 5.0,
    # The wind's pull on these meshes, against the scenarios' strengths (tuned for the
    # paper's model, whose meshes were held by their goals to the tips).
    "wind": 7.0,
}

# The paper's motion, as sumie exported it before: goals from 0.6 (the tips: loosely held) to 1.
PAPER_SOFT_BODY = {
    "mass": 1.0,
    "friction": 2.0,
    "goal_min": 0.6,
    "goal_max": 1.0,
    "goal_spring": 0.9,
    "goal_friction": 2.0,
    "pull": 0.9,
    "push": 0.9,
    "damping": 2.0,
    "bend": 6.0,
}

# The share of gravity a fully droopy leaf (long and thin) feels at --droop 1.
DROOP_GRAVITY = 0.01

# Video frames over which a bit of ink fades in as the replay's clock passes it.
REVEAL_SOFTNESS = 1.0

# The preview: at most this many seconds of replay, then this many frames of wind, this tall.
PREVIEW_REPLAY_S = 4.0
PREVIEW_WIND_FRAMES = 72
PREVIEW_HEIGHT = 540
PREVIEW_SAMPLES = 8


def parse_args(argv):
    argv = argv[argv.index("--") + 1:] if "--" in argv else []
    p = argparse.ArgumentParser(
        prog="blender --background --python scene.py --",
        description="Build sumie's plant scene; optionally save it, render a frame or a preview.",
    )
    p.add_argument("--save", metavar="FILE.blend", help="save the scene (textures packed)")
    p.add_argument("--render", metavar="FILE.png", help="render one frame to this PNG")
    p.add_argument("--frame", default="rest", metavar="N|rest|wind+N",
                   help="the frame to render: a scene frame, the painting finished and still "
                        "(rest), or N frames into the wind (default: %(default)s)")
    p.add_argument("--wind", choices=sorted(SCENE["scenarios"]), default=SCENE["wind"],
                   help="the wind scenario (default: %(default)s)")
    replay = SCENE.get("replay")
    default_replay = "off" if not replay or replay["speed"] is None else repr(replay["speed"])
    p.add_argument("--replay", default=default_replay, metavar="SPEED|off",
                   help="replay the painting SPEED times faster than it was painted, or off "
                        "(default: %(default)s)")
    p.add_argument("--droop", type=float, default=SCENE.get("droop", 1.0), metavar="N",
                   help="gravity on long thin leaves, 0 to 4 (default: %(default)s)")
    floor = SCENE.get("floor", {}).get("on", False)
    p.add_argument("--floor", choices=("on", "off"), default="on" if floor else "off",
                   help="the floor and its contact shadow (default: %(default)s)")
    p.add_argument("--motion", choices=("sumie", "paper"), default="sumie",
                   help="sumie: stiffness along each element, free tips, a living base; paper: "
                        "the paper's straight-line stiffness and goals 0.6-1 (default: %(default)s)")
    p.add_argument("--percent", type=int, default=100, metavar="P",
                   help="render at this percentage of the camera's resolution")
    p.add_argument("--samples", type=int, metavar="S",
                   help="Eevee render samples (default: 16, or %d for a preview)" % PREVIEW_SAMPLES)
    p.add_argument("--preview", metavar="DIR",
                   help="render the replay and the wind to DIR/preview.mp4 and DIR/frame_*.png")
    args = p.parse_args(argv)
    if args.samples is None:
        args.samples = PREVIEW_SAMPLES if args.preview else 16
    if args.replay.lower() == "off":
        args.speed = None
    else:
        try:
            args.speed = float(args.replay.rstrip("x"))
        except ValueError:
            p.error("--replay %s: give a speed (1 is the artist's tempo) or off" % args.replay)
        if not (args.speed > 0):
            p.error("--replay %s: the speed must be above 0" % args.replay)
    if not (0.0 <= args.droop <= 4.0):
        p.error("--droop %s: give a number from 0 to 4" % args.droop)
    return args


def timeline(speed, preview=False):
    """Where the replay and the wind fall on the scene's frames (sumie's export::replay)."""
    r = SCENE.get("replay")
    if r is None or speed is None:
        return {"start": (1, 1e30), "end": (1, 1e30), "wind_start": 1, "replays": False}
    span = r["last"] - r["first"]
    if preview:
        speed = max(speed, span / r["video_fps"] / PREVIEW_REPLAY_S)
    seconds = span / r["video_fps"] / speed
    frames = max(int(math.ceil(seconds * SCENE["fps"])), 1)
    start = 1 + r["lead"]
    end = start + frames
    return {
        "start": (start, r["first"] - 0.5),
        "end": (end, r["last"] + 0.5),
        "wind_start": end + r["hold"],
        "replays": True,
        "speed": speed,
    }


def set_input(node, names, value):
    """Sets the first of `names` the node has (input names change between Blender versions)."""
    for name in names:
        if name in node.inputs:
            node.inputs[name].default_value = value
            return


def use_eevee(scene):
    for engine in ("BLENDER_EEVEE_NEXT", "BLENDER_EEVEE"):
        try:
            scene.render.engine = engine
            return
        except TypeError:
            continue


def srgb_to_linear(c):
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def clock_group(tl):
    """A shader node group whose output is the painting's clock, in video frames: keyed from
    just before the first ink to just after the last, held on either side."""
    group = bpy.data.node_groups.new("sumie.clock", "ShaderNodeTree")
    group.outputs.new("NodeSocketFloat", "Video frame")
    out = group.nodes.new("NodeGroupOutput")
    value = group.nodes.new("ShaderNodeValue")
    value.name = "clock"
    group.links.new(value.outputs[0], out.inputs[0])
    socket = value.outputs[0]
    for frame, video in (tl["start"], tl["end"]):
        socket.default_value = video
        socket.keyframe_insert("default_value", frame=frame)
    for fc in group.animation_data.action.fcurves:
        fc.extrapolation = "CONSTANT"
        for k in fc.keyframe_points:
            k.interpolation = "LINEAR"
    return group


def material(image, timing, e, name, clock):
    """The ink, unlit: the crop's colour where its alpha is, the paper behind elsewhere; with a
    replay, each bit shown once the clock has passed its arrival frame."""
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    nodes, links = m.node_tree.nodes, m.node_tree.links
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    out.location = (600, 0)
    mix = nodes.new("ShaderNodeMixShader")
    mix.location = (400, 0)
    clear = nodes.new("ShaderNodeBsdfTransparent")
    clear.location = (200, 100)
    ink = nodes.new("ShaderNodeEmission")
    ink.location = (200, -100)
    ink.inputs["Strength"].default_value = 1.0
    tex = nodes.new("ShaderNodeTexImage")
    tex.name = "ink"
    tex.image = image
    # Mipmapped on the GPU; Closest so that, at the scan's resolution and below, the
    # antialiasing samples average the scan's own pixels (linear filtering of a mip level
    # blurs thin strokes paler than the painting).
    tex.interpolation = "Closest"
    tex.extension = "CLIP"
    tex.location = (-400, 0)
    links.new(tex.outputs["Color"], ink.inputs["Color"])
    alpha = tex.outputs["Alpha"]
    if timing is not None and clock is not None:
        uv = nodes.new("ShaderNodeTexCoord")
        uv.location = (-1200, -300)
        mapping = nodes.new("ShaderNodeMapping")
        mapping.location = (-1000, -300)
        # The timing grid's last column and row may overhang the crop; its rows run from the top.
        sx, sy = timing["uv_scale"]
        mapping.inputs["Scale"].default_value = (sx, sy, 1.0)
        mapping.inputs["Location"].default_value = (0.0, 1.0 - sy, 0.0)
        links.new(uv.outputs["UV"], mapping.inputs["Vector"])
        when = nodes.new("ShaderNodeTexImage")
        when.name = "timing"
        when.image = timing["image"]
        # Closest: each cell shows at its own arrival. Linear blends a late cell's time with its
        # early neighbours', so ink hidden under the hand and seen late showed in stripes ahead
        # of its time (the replay test measured 0.88 of the cells right; Closest 0.95).
        when.interpolation = "Closest"
        when.extension = "EXTEND"
        when.location = (-800, -300)
        links.new(mapping.outputs["Vector"], when.inputs["Vector"])
        # arrival = first + value · (last − first); shown = clamp((clock − arrival)/soft + ½).
        span = max(timing["last"] - timing["first"], 1)
        arrival = nodes.new("ShaderNodeMath")
        arrival.operation = "MULTIPLY_ADD"
        arrival.inputs[1].default_value = span
        arrival.inputs[2].default_value = timing["first"]
        arrival.location = (-600, -300)
        links.new(when.outputs["Color"], arrival.inputs[0])
        group = nodes.new("ShaderNodeGroup")
        group.node_tree = clock
        group.location = (-600, -500)
        since = nodes.new("ShaderNodeMath")
        since.operation = "SUBTRACT"
        since.location = (-400, -400)
        links.new(group.outputs[0], since.inputs[0])
        links.new(arrival.outputs[0], since.inputs[1])
        shown = nodes.new("ShaderNodeMath")
        shown.operation = "MULTIPLY_ADD"
        shown.use_clamp = True
        shown.inputs[1].default_value = 1.0 / REVEAL_SOFTNESS
        shown.inputs[2].default_value = 0.5
        shown.location = (-200, -400)
        links.new(since.outputs[0], shown.inputs[0])
        both = nodes.new("ShaderNodeMath")
        both.operation = "MULTIPLY"
        both.location = (0, -200)
        links.new(alpha, both.inputs[0])
        links.new(shown.outputs[0], both.inputs[1])
        alpha = both.outputs[0]
    links.new(alpha, mix.inputs["Fac"])
    links.new(clear.outputs[0], mix.inputs[1])
    links.new(ink.outputs[0], mix.inputs[2])
    links.new(mix.outputs[0], out.inputs["Surface"])
    m.use_backface_culling = False
    if hasattr(m, "surface_render_method"):  # Blender 4.2 and newer
        m.surface_render_method = "BLENDED"
    if hasattr(m, "blend_method"):
        m.blend_method = "BLEND"
    if hasattr(m, "shadow_method"):
        m.shadow_method = "HASHED"
    # Blend every layer, with no depth pre-pass: a bent mesh's clear parts must never hide
    # the ink behind them.
    if hasattr(m, "show_transparent_back"):
        m.show_transparent_back = True
    if hasattr(m, "use_transparency_overlap"):
        m.use_transparency_overlap = True
    return m


def load_image(path, images, colour):
    image = images.get(path)
    if image is None:
        image = bpy.data.images.load(os.path.join(HERE, path), check_existing=True)
        if colour:
            image.alpha_mode = "STRAIGHT"
        else:
            # Arrival times, not a colour: read the values as written.
            image.colorspace_settings.name = "Non-Color"
            image.alpha_mode = "NONE"
        image.pack()
        images[path] = image
    return image


def element_mesh(name, e, paper):
    """The element's mesh about its attachment, in the x–z plane, with the texture's UVs: the
    mesh over its ink, or for the paper's model a grid over its whole box."""
    if paper:
        box = e["paper_mesh"]
        (x0, z0), (x1, z1), (nx, nz) = box["min"], box["max"], box["grid"]
        verts, uvs = [], []
        for j in range(nz + 1):
            for i in range(nx + 1):
                u, v = i / nx, j / nz
                verts.append((x0 + u * (x1 - x0), 0.0, z0 + v * (z1 - z0)))
                uvs.append((1.0 - u if e["flip_u"] else u, v))
        faces = [(j * (nx + 1) + i, j * (nx + 1) + i + 1, (j + 1) * (nx + 1) + i + 1,
                  (j + 1) * (nx + 1) + i) for j in range(nz) for i in range(nx)]
    else:
        verts = [(x, 0.0, z) for x, z in e["verts"]]
        uvs, faces = e["uvs"], [tuple(f) for f in e["faces"]]
    edges = []
    if not paper:
        # Both diagonals of every quad as edges, so the soft body's edge springs resist shear:
        # the mesh bends like a leaf (stretching and squeezing its sides) instead of leaning.
        edges = [(f[0], f[2]) for f in faces] + [(f[1], f[3]) for f in faces]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, edges, faces)
    uv = mesh.uv_layers.new(name="UVMap")
    loop_verts = [0] * len(mesh.loops)
    mesh.loops.foreach_get("vertex_index", loop_verts)
    uv.data.foreach_set("uv", [c for vi in loop_verts for c in uvs[vi]])
    mesh.update()
    return mesh


def paper_stiffness(e, mesh, reach):
    """The paper's stiffness: a cosine of the straight-line distance from the anchor."""
    lx, lz = e["location"][0], e["location"][2]
    out = []
    for v in mesh.vertices:
        d = math.hypot(v.co.x + lx, v.co.z + lz)
        out.append(1.0 if reach <= 0 else math.cos(math.pi / 2 * min(d / reach, 1.0)))
    return out


def textured(e, coll, images, clock, paper=False):
    image = load_image(e["texture"], images, True)
    timing = None
    if e.get("timing") is not None:
        timing = dict(e["timing"], image=load_image(e["timing"]["texture"], images, False))
    mesh = element_mesh(e["name"], e, paper)
    mesh.materials.append(material(image, timing, e, e["name"], clock))
    obj = bpy.data.objects.new(e["name"], mesh)
    coll.objects.link(obj)
    for key in ("id", "order", "keyframe", "strokes", "image"):
        obj["sumie_" + key] = e[key]
    return obj


def floor_group():
    """Geometry nodes that lift any vertex below the floor (an object passed in, its +z up)
    back onto it: the last modifier, after the soft body, so nothing ever goes through."""
    g = bpy.data.node_groups.new("sumie.floor", "GeometryNodeTree")
    g.inputs.new("NodeSocketGeometry", "Geometry")
    g.inputs.new("NodeSocketObject", "Floor")
    g.outputs.new("NodeSocketGeometry", "Geometry")
    n, link = g.nodes, g.links.new
    gin, gout = n.new("NodeGroupInput"), n.new("NodeGroupOutput")
    info = n.new("GeometryNodeObjectInfo")
    info.transform_space = "RELATIVE"
    link(gin.outputs["Floor"], info.inputs["Object"])
    pos = n.new("GeometryNodeInputPosition")
    up = n.new("ShaderNodeVectorRotate")
    up.rotation_type = "EULER_XYZ"
    up.inputs["Vector"].default_value = (0.0, 0.0, 1.0)
    link(info.outputs["Rotation"], up.inputs["Rotation"])
    rel = n.new("ShaderNodeVectorMath")
    rel.operation = "SUBTRACT"
    link(pos.outputs[0], rel.inputs[0])
    link(info.outputs["Location"], rel.inputs[1])
    height = n.new("ShaderNodeVectorMath")
    height.operation = "DOT_PRODUCT"
    link(rel.outputs[0], height.inputs[0])
    link(up.outputs[0], height.inputs[1])
    below = n.new("ShaderNodeMath")
    below.operation = "MINIMUM"
    below.inputs[1].default_value = 0.0
    link(height.outputs["Value"], below.inputs[0])
    back = n.new("ShaderNodeVectorMath")
    back.operation = "SCALE"
    link(up.outputs[0], back.inputs[0])
    link(below.outputs[0], back.inputs["Scale"])
    lifted = n.new("ShaderNodeVectorMath")
    lifted.operation = "SUBTRACT"
    link(pos.outputs[0], lifted.inputs[0])
    link(back.outputs[0], lifted.inputs[1])
    setp = n.new("GeometryNodeSetPosition")
    link(gin.outputs["Geometry"], setp.inputs["Geometry"])
    link(lifted.outputs[0], setp.inputs["Position"])
    link(setp.outputs[0], gout.inputs["Geometry"])
    return g


def keep_above(obj, group, floor):
    mod = obj.modifiers.new("Floor", "NODES")
    mod.node_group = group
    socket = next(k for k in mod.keys() if k.startswith("Input_") and not k.endswith("_use_attribute")
                  and not k.endswith("_attribute_name"))
    mod[socket] = floor


def hang(obj, parent, verts):
    """Parents `obj` to a triangle of `parent`'s vertices, keeping where it is now."""
    bpy.context.view_layer.update()
    world = obj.matrix_world.copy()
    obj.parent = parent
    obj.parent_type = "VERTEX_3"
    obj.parent_vertices = verts
    obj.matrix_parent_inverse = Matrix.Identity(4)
    bpy.context.view_layer.update()
    # matrix_world = frame · parent_inverse · basis: solve for the parent inverse.
    frame = obj.matrix_world @ obj.matrix_basis.inverted()
    obj.matrix_parent_inverse = frame.inverted() @ world @ obj.matrix_basis.inverted()


def soft_body(obj, e, args, cache, droop, reach):
    paper = args.motion == "paper"
    settings = PAPER_SOFT_BODY if paper else SOFT_BODY
    goal = obj.vertex_groups.new(name="goal")
    if paper:
        weights = paper_stiffness(e, obj.data, reach)
    else:
        # Blender raises the goal to the 4th power before it springs: the group holds the
        # stiffness's 4th root, so the goal that springs is the cosine itself.
        weights = [k ** 0.25 for k in e["stiffness"]]
    for i, w in enumerate(weights):
        goal.add([i], w, "REPLACE")
    obj.modifiers.new("Softbody", "SOFT_BODY")
    sb = obj.soft_body
    sb.use_goal = True
    sb.vertex_group_goal = "goal"
    sb.goal_min, sb.goal_max, sb.goal_default = settings["goal_min"], settings["goal_max"], 1.0
    sb.goal_spring = settings["goal_spring"]
    sb.goal_friction = settings["goal_friction"]
    sb.mass = settings["mass"]
    sb.friction = settings["friction"]
    sb.use_edges = True
    sb.pull, sb.push = settings["pull"], settings["push"]
    sb.damping = settings["damping"]
    sb.bend = settings["bend"]
    # Shear is resisted by the quads' diagonal edges (element_mesh): Blender's stiff quads
    # blow up under a storm.
    sb.use_stiff_quads = False
    sb.effector_weights.wind = settings.get("wind", 1.0)
    sb.effector_weights.gravity = 0.0 if paper else droop * DROOP_GRAVITY * e["droop"]
    pc = obj.modifiers["Softbody"].point_cache
    pc.frame_start, pc.frame_end = cache


def add_plant(plant, images, args, tl, clock, frames, floor):
    coll = bpy.data.collections.new(plant["name"])
    bpy.context.scene.collection.children.link(coll)
    anchor = bpy.data.objects.new(plant["name"] + ".anchor", None)
    anchor.empty_display_type = "PLAIN_AXES"
    anchor.empty_display_size = plant["height_m"] / 10
    anchor.location = plant["location"]
    anchor.rotation_euler = (0.0, 0.0, plant["yaw"])
    for key in ("session", "height_m", "reach_m", "mirror"):
        anchor["sumie_" + key] = plant[key]
    coll.objects.link(anchor)
    if args.motion == "sumie":
        # The living base: the whole plant leans about its anchor with the wind.
        offset = tl["wind_start"] - 1
        for f, a in SCENE["scenarios"][args.wind]["base"]:
            if offset + f > frames:
                break
            anchor.rotation_euler[1] = a
            anchor.keyframe_insert(data_path="rotation_euler", index=1, frame=offset + f)
        anchor.rotation_euler[1] = 0.0
    # The anchor's rest pose (before the wind), to place everything else.
    rest = Matrix.Translation(plant["location"]) @ Matrix.Rotation(plant["yaw"], 4, "Z")
    cache = (tl["wind_start"], frames)
    group = floor_group() if floor is not None else None
    objects = {}
    paper = args.motion == "paper"
    # Parents before the elements that grow from them.
    ordered, placed = [], set()
    while len(ordered) < len(plant["elements"]):
        for e in plant["elements"]:
            p = e["parent"]["element"] if e["parent"] else None
            if e["name"] not in placed and (p is None or p in placed):
                ordered.append(e)
                placed.add(e["name"])
    for e in ordered:
        obj = textured(e, coll, images, clock, paper)
        obj.parent = anchor
        obj.location = e["location"]
        obj["sumie_length_m"] = e["length_m"]
        obj["sumie_parent"] = ""
        if not paper:
            if e["parent"] is not None:
                hang(obj, objects[e["parent"]["element"]], e["parent"]["verts"])
                obj["sumie_parent"] = e["parent"]["element"]
            along = obj.data.attributes.new("sumie_along", "FLOAT", "POINT")
            along.data.foreach_set("value", e["along"])
        soft_body(obj, e, args, cache, args.droop, plant["reach_m"])
        if group is not None:
            keep_above(obj, group, floor)
        objects[e["name"]] = obj
    for d in plant.get("decals", []):
        obj = textured(d, coll, images, clock)
        obj.matrix_world = rest @ Matrix.Translation(d["location"])
        obj["sumie_decal"] = True
    return coll


def add_wind(scene, chosen, offset, paper):
    """A wind force field (made by the operator: a plain empty has no field) with every
    scenario keyframed as its own action, from frame `offset` + 1, the chosen one assigned. Only
    the field and its direction are keyframed: keyframing visibility (hide_viewport) would stop
    the soft bodies."""
    coll = bpy.data.collections.new("Wind")
    scene.collection.children.link(coll)
    view_layer = bpy.context.view_layer
    view_layer.active_layer_collection = view_layer.layer_collection.children[coll.name]
    bpy.ops.object.effector_add(type="WIND", location=SCENE["wind_origin"])
    wind = bpy.context.view_layer.objects.active
    wind.name = "Wind"
    wind.field.flow = 0.0
    wind.field.seed = 7
    wind.empty_display_size = SCENE["plants_height_m"] / 4
    actions = {}
    for name, sc in SCENE["scenarios"].items():
        for k in sc["keys"]:
            wind.field.strength = k["strength"]
            wind.field.noise = k["noise"]
            # The field blows along the empty's z: turn it to +x, then by the direction, within
            # the painting's plane (up from +x) for sumie's motion, so the flat elements sway
            # where the camera sees them; towards +y (away) for the paper's, as before.
            d = math.radians(k["direction_deg"])
            if paper:
                wind.rotation_euler = (0.0, math.pi / 2, d)
            else:
                wind.rotation_euler = (0.0, math.pi / 2 - d, 0.0)
            f = offset + k["frame"]
            wind.keyframe_insert(data_path="field.strength", frame=f)
            wind.keyframe_insert(data_path="field.noise", frame=f)
            wind.keyframe_insert(data_path="rotation_euler", frame=f)
        action = wind.animation_data.action
        action.name = "wind." + name
        action.use_fake_user = True
        actions[name] = action
        wind.animation_data.action = None
    wind.animation_data.action = actions[chosen]
    # Switch collections back, so later objects are not made in this one.
    view_layer.active_layer_collection = view_layer.layer_collection
    return wind


def add_camera_and_light(scene, floor_on):
    c = SCENE["camera"]
    data = bpy.data.cameras.new("Camera")
    if c.get("ortho"):
        # Orthographic from the front, exactly the scan: at rest the render is the painting.
        w, h = c["ortho"]
        data.type = "ORTHO"
        data.ortho_scale = max(w, h)
        data.sensor_fit = "AUTO"
    else:
        data.lens, data.sensor_width, data.sensor_fit = c["lens_mm"], c["sensor_mm"], "AUTO"
    data.clip_start, data.clip_end = c["clip_start"], c["clip_end"]
    cam = bpy.data.objects.new("Camera", data)
    cam.location = c["location"]
    cam.rotation_euler = (math.pi / 2, 0.0, 0.0)  # looking along +y, z up
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y = c["resolution"]
    sun_data = bpy.data.lights.new("Sun", "SUN")
    sun_data.energy = 2.0
    if hasattr(sun_data, "use_contact_shadow"):
        sun_data.use_contact_shadow = floor_on
    sun = bpy.data.objects.new("Sun", sun_data)
    # From the front, above and a little to the left: its shadow falls on the floor behind.
    sun.rotation_euler = (math.radians(40), 0.0, math.radians(-20))
    sun.location = (c["target"][0], c["location"][1] / 2, c["target"][2] * 2 + 1)
    scene.collection.objects.link(sun)


def add_floor(scene):
    """A paper-toned floor at the lowest point of the plant at rest."""
    z = SCENE["floor"]["z"]
    size = SCENE["plants_height_m"] * 8
    mesh = bpy.data.meshes.new("Floor")
    h = size / 2
    mesh.from_pydata([(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], [], [(0, 1, 2, 3)])
    floor = bpy.data.objects.new("Floor", mesh)
    c = SCENE["camera"]["target"]
    floor.location = (c[0], c[1] + h / 2, z)
    m = bpy.data.materials.new("Floor")
    m.use_nodes = True
    bsdf = m.node_tree.nodes.get("Principled BSDF")
    paper = [srgb_to_linear(v) for v in SCENE["paper"]]
    bsdf.inputs["Base Color"].default_value = (*paper, 1.0)
    set_input(bsdf, ("Specular IOR Level", "Specular"), 0.0)
    set_input(bsdf, ("Roughness",), 1.0)
    mesh.materials.append(m)
    scene.collection.objects.link(floor)
    return floor


def set_world(scene):
    world = scene.world or bpy.data.worlds.new("World")
    scene.world = world
    world.use_nodes = True
    bg = world.node_tree.nodes.get("Background")
    # The scan's paper behind the ink, exactly: with the Standard transform and unlit ink, the
    # rest frame reproduces the scan's tones.
    paper = [srgb_to_linear(v) for v in SCENE["paper"]]
    bg.inputs["Color"].default_value = (*paper, 1.0)
    bg.inputs["Strength"].default_value = 1.0
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    scene.render.dither_intensity = 0.0
    # A narrow pixel filter: the rest frame is as sharp as the scan.
    scene.render.filter_size = 0.75


def build(args, preview=False):
    if bpy.app.background:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        bpy.context.preferences.system.anisotropic_filter = "FILTER_16"
    scene = bpy.context.scene
    tl = timeline(args.speed, preview)
    wind_frames = PREVIEW_WIND_FRAMES if preview else SCENE["scenarios"][args.wind]["frames"]
    frames = tl["wind_start"] - 1 + wind_frames
    scene.render.fps = SCENE["fps"]
    scene.frame_start, scene.frame_end = 1, frames
    scene["sumie_wind_start"] = tl["wind_start"]
    scene["sumie_rest_frame"] = max(tl["wind_start"] - 1, 1)
    scene["sumie_replay"] = [tl["start"][0], tl["start"][1], tl["end"][0], tl["end"][1]] \
        if tl["replays"] else []
    scene["sumie_motion"] = args.motion
    use_eevee(scene)
    if hasattr(scene, "eevee"):
        scene.eevee.taa_render_samples = args.samples
        scene.eevee.use_soft_shadows = True
    scene.render.resolution_percentage = args.percent
    set_world(scene)
    floor_on = args.floor == "on" and "floor" in SCENE
    floor = add_floor(scene) if floor_on else None
    clock = clock_group(tl) if tl["replays"] else None
    images = {}
    elements = 0
    for plant in SCENE["plants"]:
        add_plant(plant, images, args, tl, clock, frames, floor)
        elements += len(plant["elements"])
    add_wind(scene, args.wind, tl["wind_start"] - 1, args.motion == "paper")
    add_camera_and_light(scene, floor_on)
    scene.frame_set(1)
    return scene, elements, tl


def frame_number(text, scene):
    """--frame: a number, `rest` or `wind+N`."""
    if text == "rest":
        return scene["sumie_rest_frame"]
    if text.startswith("wind+"):
        return scene["sumie_wind_start"] - 1 + int(text[5:])
    return int(text)


def go_to(scene, frame):
    """Steps the soft bodies frame by frame from where they start to `frame`."""
    for f in range(max(min(scene["sumie_wind_start"], frame) - 1, scene.frame_start), frame + 1):
        scene.frame_set(f)


def render_preview(scene, tl, out_dir):
    """The replay and the wind as PNG frames and an H.264 video, and which six frames make the
    strip (three of the painting being made, the finished painting, two of the wind)."""
    os.makedirs(out_dir, exist_ok=True)
    long_side = max(scene.render.resolution_x, scene.render.resolution_y)
    short_side = min(scene.render.resolution_x, scene.render.resolution_y)
    # Even sides for the video.
    scene.render.resolution_percentage = max(int(PREVIEW_HEIGHT * 100 / long_side), 1)
    if scene.render.resolution_y < scene.render.resolution_x:
        scene.render.resolution_percentage = max(int(PREVIEW_HEIGHT * 100 / short_side), 1)
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGB"
    scene.render.filepath = os.path.join(os.path.abspath(out_dir), "frame_")
    total = scene.frame_end - scene.frame_start + 1

    def done(s, *_):
        print("sumie preview: frame %d/%d" % (s.frame_current - s.frame_start + 1, total), flush=True)

    bpy.app.handlers.render_post.append(done)
    bpy.ops.render.render(animation=True)
    bpy.app.handlers.render_post.remove(done)
    w = scene.render.resolution_x * scene.render.resolution_percentage // 100
    h = scene.render.resolution_y * scene.render.resolution_percentage // 100
    # The video, from the frames, through the sequencer.
    video = bpy.data.scenes.new("sumie.preview")
    video.render.resolution_x, video.render.resolution_y = w - w % 2, h - h % 2
    video.render.resolution_percentage = 100
    video.render.fps = scene.render.fps
    video.frame_start, video.frame_end = 1, total
    ed = video.sequence_editor_create()
    names = ["frame_%04d.png" % f for f in range(scene.frame_start, scene.frame_end + 1)]
    strip = ed.sequences.new_image("frames", os.path.join(out_dir, names[0]), 1, 1)
    for n in names[1:]:
        strip.elements.append(n)
    strip.frame_final_duration = total
    video.render.image_settings.file_format = "FFMPEG"
    video.render.ffmpeg.format = "MPEG4"
    video.render.ffmpeg.codec = "H264"
    video.render.ffmpeg.constant_rate_factor = "MEDIUM"
    video.render.filepath = os.path.join(os.path.abspath(out_dir), "preview.mp4")
    video.view_settings.view_transform = "Standard"
    bpy.ops.render.render(animation=True, scene=video.name)
    wind = scene["sumie_wind_start"]
    if tl["replays"]:
        (a, _), (b, _) = tl["start"], tl["end"]
        picks = [a + (b - a) * k // 4 for k in (1, 2, 3)] + [min(b + (wind - b) // 2, wind - 1),
                                                             wind + 24, wind + 70]
        labels = ["painting 25%", "painting 50%", "painting 75%", "painted", "wind +1 s",
                  "wind +2.9 s"]
    else:
        picks = [wind + f for f in (0, 12, 24, 36, 48, 66)]
        labels = ["wind +%.1f s" % ((p - wind) / SCENE["fps"]) for p in picks]
    picks = [min(max(p, scene.frame_start), scene.frame_end) for p in picks]
    with open(os.path.join(out_dir, "preview.json"), "w") as f:
        json.dump({
            "video": "preview.mp4",
            "frames": total,
            "fps": scene.render.fps,
            "size": [w, h],
            "strip": ["frame_%04d.png" % p for p in picks],
            "strip_frames": picks,
            "labels": labels,
            "wind_start": wind,
            "replay_speed": tl.get("speed"),
        }, f, indent=1)
    return "rendered %d preview frames and preview.mp4 to %s" % (total, out_dir)


def main():
    args = parse_args(sys.argv)
    scene, elements, tl = build(args, preview=bool(args.preview))
    done = ["built %d plant(s), %d elements, wind %s" % (len(SCENE["plants"]), elements, args.wind)]
    done.append("replay %s" % ("%g×" % tl["speed"] if tl["replays"] else "off"))
    done.extend(SCENE.get("notes") or [])
    if args.save:
        path = os.path.abspath(args.save)
        bpy.ops.wm.save_as_mainfile(filepath=path, check_existing=False)
        done.append("saved " + path)
    if args.render:
        frame = frame_number(args.frame, scene)
        go_to(scene, frame)
        scene.render.filepath = os.path.abspath(args.render)
        bpy.ops.render.render(write_still=True)
        done.append("rendered frame %d to %s" % (frame, scene.render.filepath))
    if args.preview:
        done.append(render_preview(scene, tl, args.preview))
    print("sumie scene: " + "; ".join(done))


if __name__ == "__main__":
    try:
        main()
    except SystemExit:
        raise
    except Exception:  # Blender would exit 0 after a failed script: fail loudly instead.
        traceback.print_exc()
        sys.exit(1)
