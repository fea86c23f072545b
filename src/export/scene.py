"""A sumie plant scene for Blender 3.4 and newer, written by sumie export (or sumie scene compose).

Run it headless to build the scene, save it and render a frame:

    blender --background --python scene.py -- [--save FILE.blend] [--render FILE.png] [--frame N]
        [--wind calm|breeze|gusty|storm] [--percent P] [--samples S]

It builds one collection per plant. Each painted element is a subdivided grid (so it can bend)
textured with its ink as an alpha image, layered in depth by painting order and parented to an
empty at the plant's anchor (its root). A `goal` vertex group holds the paper's stiffness, a
cosine from 1 at the anchor to 0 at the farthest tip, and drives a Soft Body modifier; a wind
force field carries ready keyframed scenarios (the actions wind.calm, wind.breeze, wind.gusty and
wind.storm; switch the Wind object's action to change it). A camera and a sun frame the plants.
The textures are read from textures/ next to this file and packed, so a saved .blend stands
alone. Run with a window (`blender FILE.blend --python scene.py`), it adds the plants to the open
file instead of starting from an empty one.
"""

import argparse
import json
import math
import os
import sys
import traceback

import bpy

# The scene, as sumie wrote it: the plants, their elements and the wind scenarios.
SCENE = json.loads(r'''__SUMIE_SCENE__''')

HERE = os.path.dirname(os.path.abspath(__file__))

# Soft body settings. Blender raises the goal to the 4th power before it springs, so weights
# map to goals from 0.6 (the tips: loosely held, and elements off the stalk stay with the plant)
# to 1 (the anchor: pinned); the edges and bending keep each element's shape.
SOFT_BODY = {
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


def parse_args(argv):
    argv = argv[argv.index("--") + 1:] if "--" in argv else []
    p = argparse.ArgumentParser(
        prog="blender --background --python scene.py --",
        description="Build sumie's plant scene; optionally save it and render a frame.",
    )
    p.add_argument("--save", metavar="FILE.blend", help="save the scene (textures packed)")
    p.add_argument("--render", metavar="FILE.png", help="render a frame to this PNG")
    p.add_argument("--frame", type=int, default=1, help="the frame to render (simulated from 1)")
    p.add_argument("--wind", choices=sorted(SCENE["scenarios"]), default=SCENE["wind"],
                   help="the wind scenario (default: %(default)s)")
    p.add_argument("--percent", type=int, default=100,
                   help="render at this percentage of the camera's resolution")
    p.add_argument("--samples", type=int, default=32, help="Eevee render samples")
    return p.parse_args(argv)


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


def material(image, name):
    """Ink on a transparent quad: the image's colour and alpha, no shine, seen from both sides."""
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    nodes, links = m.node_tree.nodes, m.node_tree.links
    bsdf = nodes.get("Principled BSDF")
    tex = nodes.new("ShaderNodeTexImage")
    tex.image = image
    tex.interpolation = "Linear"
    tex.extension = "CLIP"
    tex.location = (-400, 200)
    links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    links.new(tex.outputs["Alpha"], bsdf.inputs["Alpha"])
    set_input(bsdf, ("Specular IOR Level", "Specular"), 0.0)
    set_input(bsdf, ("Roughness",), 1.0)
    m.use_backface_culling = False
    if hasattr(m, "surface_render_method"):  # Blender 4.2 and newer
        m.surface_render_method = "BLENDED"
    if hasattr(m, "blend_method"):
        m.blend_method = "BLEND"
    if hasattr(m, "shadow_method"):
        m.shadow_method = "HASHED"
    # Blend every layer, with no depth pre-pass: a bent quad's clear parts must never hide
    # the ink behind them.
    if hasattr(m, "show_transparent_back"):
        m.show_transparent_back = True
    if hasattr(m, "use_transparency_overlap"):
        m.use_transparency_overlap = True
    return m


def grid_mesh(name, e):
    """A (nx+1)×(nz+1) grid in the x–z plane, centred on the origin, with the texture's UVs."""
    (w, h), (nx, nz) = e["size"], e["grid"]
    verts, uvs = [], []
    for j in range(nz + 1):
        for i in range(nx + 1):
            u, v = i / nx, j / nz
            verts.append(((u - 0.5) * w, 0.0, (v - 0.5) * h))
            uvs.append((1.0 - u if e["flip_u"] else u, v))
    faces = []
    for j in range(nz):
        for i in range(nx):
            a = j * (nx + 1) + i
            faces.append((a, a + 1, a + nx + 2, a + nx + 1))
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    uv = mesh.uv_layers.new(name="UVMap")
    loop_verts = [0] * len(mesh.loops)
    mesh.loops.foreach_get("vertex_index", loop_verts)
    uv.data.foreach_set("uv", [c for vi in loop_verts for c in uvs[vi]])
    mesh.update()
    return mesh, verts


def stiffness(d, reach):
    """The paper's stiffness: a cosine from 1 at the anchor to 0 at the farthest tip."""
    if reach <= 0:
        return 1.0
    return math.cos(math.pi / 2 * min(d / reach, 1.0))


def add_element(e, plant, anchor, coll, images, frames):
    image = images.get(e["texture"])
    if image is None:
        image = bpy.data.images.load(os.path.join(HERE, e["texture"]), check_existing=True)
        image.alpha_mode = "STRAIGHT"
        image.pack()
        images[e["texture"]] = image
    mesh, verts = grid_mesh(e["name"], e)
    mesh.materials.append(material(image, e["name"]))
    obj = bpy.data.objects.new(e["name"], mesh)
    coll.objects.link(obj)
    obj.parent = anchor
    obj.location = e["location"]
    obj.rotation_euler = (0.0, e["rotation_y"], 0.0)
    for key in ("id", "order", "keyframe", "strokes", "image"):
        obj["sumie_" + key] = e[key]
    # Stiffness by distance from the anchor, measured where the vertex rests in the plant.
    goal = obj.vertex_groups.new(name="goal")
    c, s = math.cos(e["rotation_y"]), math.sin(e["rotation_y"])
    lx, lz = e["location"][0], e["location"][2]
    for i, (x, _, z) in enumerate(verts):
        px, pz = c * x + s * z + lx, -s * x + c * z + lz
        goal.add([i], stiffness(math.hypot(px, pz), plant["reach_m"]), "REPLACE")
    obj.modifiers.new("Softbody", "SOFT_BODY")
    sb = obj.soft_body
    sb.use_goal = True
    sb.vertex_group_goal = "goal"
    sb.goal_min, sb.goal_max, sb.goal_default = SOFT_BODY["goal_min"], SOFT_BODY["goal_max"], 1.0
    sb.goal_spring = SOFT_BODY["goal_spring"]
    sb.goal_friction = SOFT_BODY["goal_friction"]
    sb.mass = SOFT_BODY["mass"]
    sb.friction = SOFT_BODY["friction"]
    sb.use_edges = True
    sb.pull, sb.push = SOFT_BODY["pull"], SOFT_BODY["push"]
    sb.damping = SOFT_BODY["damping"]
    sb.bend = SOFT_BODY["bend"]
    sb.use_stiff_quads = False
    sb.effector_weights.gravity = 0.0
    cache = obj.modifiers["Softbody"].point_cache
    cache.frame_start, cache.frame_end = 1, frames
    return obj


def add_plant(plant, images, frames):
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
    for e in plant["elements"]:
        add_element(e, plant, anchor, coll, images, frames)
    return coll


def add_wind(scene, chosen):
    """A wind force field (made by the operator: a plain empty has no field) with every
    scenario keyframed as its own action, the chosen one assigned. Only the field and its
    direction are keyframed: keyframing visibility (hide_viewport) would stop the soft bodies."""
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
            # The field blows along the empty's z: turn it to +x, then by the direction.
            wind.rotation_euler = (0.0, math.pi / 2, math.radians(k["direction_deg"]))
            wind.keyframe_insert(data_path="field.strength", frame=k["frame"])
            wind.keyframe_insert(data_path="field.noise", frame=k["frame"])
            wind.keyframe_insert(data_path="rotation_euler", frame=k["frame"])
        action = wind.animation_data.action
        action.name = "wind." + name
        action.use_fake_user = True
        actions[name] = action
        wind.animation_data.action = None
    wind.animation_data.action = actions[chosen]
    return wind


def add_camera_and_light(scene):
    c = SCENE["camera"]
    data = bpy.data.cameras.new("Camera")
    data.lens, data.sensor_width, data.sensor_fit = c["lens_mm"], c["sensor_mm"], "AUTO"
    data.clip_start, data.clip_end = c["clip_start"], c["clip_end"]
    cam = bpy.data.objects.new("Camera", data)
    cam.location = c["location"]
    cam.rotation_euler = (math.pi / 2, 0.0, 0.0)  # looking along +y, z up
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.resolution_x, scene.render.resolution_y = c["resolution"]
    sun_data = bpy.data.lights.new("Sun", "SUN")
    sun_data.energy = 0.6
    sun = bpy.data.objects.new("Sun", sun_data)
    # From the front, above and a little to the left.
    sun.rotation_euler = (math.radians(60), 0.0, math.radians(-20))
    sun.location = (c["target"][0], c["location"][1] / 2, c["target"][2] * 2 + 1)
    scene.collection.objects.link(sun)


def set_world(scene):
    world = scene.world or bpy.data.worlds.new("World")
    scene.world = world
    world.use_nodes = True
    bg = world.node_tree.nodes.get("Background")
    # A warm paper tone behind the ink.
    bg.inputs["Color"].default_value = (0.80, 0.77, 0.70, 1.0)
    bg.inputs["Strength"].default_value = 1.0
    scene.view_settings.view_transform = "Standard"


def build(args):
    if bpy.app.background:
        bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    frames = SCENE["scenarios"][args.wind]["frames"]
    scene.render.fps = SCENE["fps"]
    scene.frame_start, scene.frame_end = 1, frames
    use_eevee(scene)
    if hasattr(scene, "eevee"):
        scene.eevee.taa_render_samples = args.samples
    scene.render.resolution_percentage = args.percent
    set_world(scene)
    images = {}
    elements = 0
    for plant in SCENE["plants"]:
        add_plant(plant, images, frames)
        elements += len(plant["elements"])
    add_wind(scene, args.wind)
    add_camera_and_light(scene)
    scene.frame_set(1)
    return scene, elements


def main():
    args = parse_args(sys.argv)
    scene, elements = build(args)
    done = ["built %d plant(s), %d elements, wind %s" % (len(SCENE["plants"]), elements, args.wind)]
    if args.save:
        path = os.path.abspath(args.save)
        bpy.ops.wm.save_as_mainfile(filepath=path, check_existing=False)
        done.append("saved " + path)
    if args.render:
        # The soft bodies simulate frame by frame from the start.
        for f in range(scene.frame_start, max(args.frame, scene.frame_start) + 1):
            scene.frame_set(f)
        scene.render.filepath = os.path.abspath(args.render)
        bpy.ops.render.render(write_still=True)
        done.append("rendered frame %d to %s" % (args.frame, scene.render.filepath))
    print("sumie scene: " + "; ".join(done))


if __name__ == "__main__":
    try:
        main()
    except SystemExit:
        raise
    except Exception:  # Blender would exit 0 after a failed script: fail loudly instead.
        traceback.print_exc()
        sys.exit(1)
