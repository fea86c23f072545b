"""Builds sumie's scene once per wind scenario (replay off) in one Blender process and measures
how the soft bodies behave over FRAMES frames of each: whether every vertex stays finite, the
most any vertex moves from rest, how far the longest element's tip moves at its most and at the
end, and how close anything comes to the floor. Writes JSON for tests/export.rs; asserts nothing.

    blender --background --python winds.py -- SCENE.py OUT.json FRAMES [SCENE.py options...]
"""

import json
import math
import runpy
import sys

import bpy

argv = sys.argv[sys.argv.index("--") + 1:]
script, out_path, frames = argv[0], argv[1], int(argv[2])
extra = argv[3:]
module = runpy.run_path(script, run_name="sumie_scene")
results = {}
for wind in sorted(module["SCENE"]["scenarios"]):
    args = module["parse_args"](["--", "--wind", wind, "--replay", "off"] + extra)
    scene, _, tl = module["build"](args)
    meshes = [o for o in scene.objects if o.type == "MESH" and o.get("sumie_length_m") is not None]
    longest = max(meshes, key=lambda o: o["sumie_length_m"])
    along = longest.data.attributes.get("sumie_along")
    tip = max(range(len(longest.data.vertices)), key=lambda i: along.data[i].value) if along else 0
    floor = bpy.data.objects.get("Floor")
    floor_z = floor.matrix_world.translation.z if floor else None

    def world(depsgraph):
        out = {}
        for o in meshes:
            ev = o.evaluated_get(depsgraph)
            m = ev.to_mesh()
            out[o.name] = [ev.matrix_world @ v.co for v in m.vertices]
            ev.to_mesh_clear()
        return out

    start = scene["sumie_wind_start"]
    scene.frame_set(start)
    rest = world(bpy.context.evaluated_depsgraph_get())
    finite, worst, tip_max, clearance = True, 0.0, 0.0, math.inf
    for f in range(start + 1, start + frames):
        scene.frame_set(f)
        now = world(bpy.context.evaluated_depsgraph_get())
        for name, ps in now.items():
            for i, p in enumerate(ps):
                if not all(math.isfinite(c) for c in p):
                    finite = False
                    continue
                worst = max(worst, (p - rest[name][i]).length)
                if floor_z is not None:
                    clearance = min(clearance, p.z - floor_z)
        if finite:
            tip_max = max(tip_max, (now[longest.name][tip] - rest[longest.name][tip]).length)
    results[wind] = {
        "finite": finite,
        "max_moved": worst,
        "tip_max": tip_max,
        "tip_end": (now[longest.name][tip] - rest[longest.name][tip]).length if finite else None,
        "longest": longest.name,
        "longest_length_m": longest["sumie_length_m"],
        "floor_clearance": None if floor_z is None else clearance,
        "frames": frames,
    }
    print("winds: %s %s" % (wind, json.dumps(results[wind])), flush=True)
with open(out_path, "w") as f:
    json.dump(results, f, indent=1)
print("winds: wrote " + out_path)
