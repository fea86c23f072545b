"""Renders a saved sumie scene against its session, in a Blender process of its own, and writes
the figures as JSON for tests/export.rs to judge (this script only measures; it asserts nothing):

- the rest frame (the painting finished, before the wind) against the scan resampled to the
  render's pixels (each pixel the exact mean of the scan's area it covers), over the plant's
  ink (the plant elements' crops laid back on the scan): the mean absolute difference in grey
  levels, and how much paler than the scan the root is (its solid ink: within a tenth of the
  ink's height of the anchor, a pixel inside the ink's edge, darker in the scan than halfway to
  the paper) — per pixel in its core (two pixels inside every edge), as a 3×3 tone over all of
  it, and per pixel over all of it, where a notch of paper between two strokes moves by a
  fraction of a pixel;
- the replay at five times, against timing/arrival.png: the IoU, cell by cell, of the ink the
  render shows and the ink it shows at rest (at the same resolution) that had arrived by the
  matching video frame; and, so that a blank render can't pass, the IoU of the rest frame's
  cells and the plant's.

    blender --background --python fidelity.py -- BLEND SESSION_DIR OUT.json PNG_DIR PERCENT
        [REPLAY_PERCENT]

PNG_DIR gets rest.png, rest-diff.png and replay-N.png, to look at.
"""

import json
import math
import os
import sys

import bpy
import numpy as np

argv = sys.argv[sys.argv.index("--") + 1:]
blend, session, out_path, png_dir = argv[:4]
percent = int(argv[4])
replay_percent = int(argv[5]) if len(argv) > 5 else percent
os.makedirs(png_dir, exist_ok=True)
bpy.ops.wm.open_mainfile(filepath=blend)
scene = bpy.context.scene
config = json.load(open(os.path.join(session, "elements.json")))
sw, sh = config["scan"]["width"], config["scan"]["height"]


def read_png(path):
    """An image file as an array, rows from the top, values as stored (0–1)."""
    img = bpy.data.images.load(path, check_existing=False)
    if img.is_float:
        img.colorspace_settings.name = "Non-Color"
    w, h = img.size
    px = np.empty(w * h * 4, dtype=np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    return px.reshape(h, w, 4)[::-1]


def grey(rgb):
    return (rgb[..., 0] * 0.299 + rgb[..., 1] * 0.587 + rgb[..., 2] * 0.114) * 255.0


def area_weights(n, out_n):
    """The share of each of `n` input pixels in each of `out_n` output pixels covering the same
    span: exact fractional overlaps, rows summing to 1."""
    edges = np.arange(out_n + 1) * n / out_n
    lo = np.maximum(edges[:-1, None], np.arange(n)[None, :])
    hi = np.minimum(edges[1:, None], np.arange(n)[None, :] + 1)
    w = np.clip(hi - lo, 0, None)
    return w / w.sum(axis=1, keepdims=True)


def block_mean(a, out_h, out_w):
    """The mean of `a` (2-D) over the area each of `out_h`×`out_w` pixels covers (fractions of a
    pixel counted as fractions), as a camera framing `a` exactly sees it."""
    h, w = a.shape
    return area_weights(h, out_h) @ a @ area_weights(w, out_w).T


def render(frame, pct, path):
    scene.frame_set(frame)
    scene.render.resolution_percentage = pct
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    return read_png(path)


# The plant's ink: its elements' alpha laid back on the scan (and where two or more overlap).
plant = np.zeros((sh, sw), dtype=bool)
layers = np.zeros((sh, sw), dtype=np.uint8)
for e in config["elements"]:
    if e.get("role", "plant") != "plant":
        continue
    crop = read_png(os.path.join(session, e["image"]))[..., 3] > 0.5
    b = e["bbox_px"]
    plant[b["y"]:b["y"] + b["height"], b["x"]:b["x"] + b["width"]] |= crop
    layers[b["y"]:b["y"] + b["height"], b["x"]:b["x"] + b["width"]] += crop
scan = read_png(config["scan"]["file"])
scan_grey = grey(scan[..., :3])

report = {"scan": [sw, sh]}
rest = render(scene["sumie_rest_frame"], percent, os.path.join(png_dir, "rest.png"))
rh, rw = rest.shape[:2]
rest_grey = grey(rest[..., :3])
scan_small = block_mean(scan_grey, rh, rw)
ink = block_mean(plant.astype(float), rh, rw) > 0.5
diff = rest_grey - scan_small
# The root: the plant's ink within a tenth of the ink's height of the anchor.
ys, xs = np.nonzero(plant)
extent = (ys.max() - ys.min()) * rh / sh
ax, ay = config["anchor"]["x"] * rw, config["anchor"]["y"] * rh
gy, gx = np.mgrid[0:rh, 0:rw]
near_root = np.hypot(gx + 0.5 - ax, gy + 0.5 - ay) <= 0.1 * extent
# Inside the ink, a pixel from its edge: an edge pixel's tone depends on where within it the
# edge falls, which a sub-pixel shift changes by tens of grey levels.
inside = ink.copy()
for dy in (-1, 0, 1):
    for dx in (-1, 0, 1):
        inside &= np.roll(np.roll(ink, dy, 0), dx, 1)
# The root's ink: where, in the scan, it is solid ink (darker than halfway to the paper), not a
# sliver of paper between strokes that meet there.
paper_grey = float(np.median(scan_small[~block_mean(plant.astype(float), rh, rw).astype(bool)]))
solid = scan_small < paper_grey / 2
root = inside & near_root & solid
# The root's core: two pixels inside the ink's edge and inside the scan's solid ink, where no
# edge falls within a pixel's reach and each pixel can be judged alone.
core = root.copy()
for dy in range(-2, 3):
    for dx in range(-2, 3):
        core &= np.roll(np.roll(ink & solid, dy, 0), dx, 1)
def smooth(a):
    """A 3×3 box: the tone around each pixel, not where within it an edge or a grain falls."""
    out = np.zeros_like(a)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            out += np.roll(np.roll(a, dy, 0), dx, 1)
    return out / 9.0


tone = smooth(rest_grey) - smooth(scan_small)
overlap = inside & (block_mean((layers >= 2).astype(float), rh, rw) > 0.5)
near_ink = ink.copy()
for dy in range(-2, 3):
    for dx in range(-2, 3):
        near_ink |= np.roll(np.roll(ink, dy, 0), dx, 1)
report["rest"] = {
    "shown_away": int(((rest_grey < paper_grey - 30) & ~near_ink).sum()),
    "frame": scene["sumie_rest_frame"],
    "size": [rw, rh],
    "ink_pixels": int(ink.sum()),
    "mean_abs_diff": float(np.abs(diff[ink]).mean()),
    "mean_diff": float(diff[ink].mean()),
    "p99_abs_diff": float(np.percentile(np.abs(diff[ink]), 99)),
    "inside_mean_abs_diff": float(np.abs(diff[inside]).mean()),
    "overlap_pixels": int(overlap.sum()),
    "overlap_mean_diff": float(diff[overlap].mean()) if overlap.any() else None,
    "overlap_mean_abs_diff": float(np.abs(diff[overlap]).mean()) if overlap.any() else None,
    "root_pixels": int(root.sum()),
    "root_edge_palest": float(diff[ink & near_root].max()) if (ink & near_root).any() else None,
    "root_inside_palest": float(diff[inside & near_root].max()) if (inside & near_root).any() else None,
    "paper_grey": paper_grey,
    "root_palest_pixel": float(diff[root].max()) if root.any() else None,
    "root_palest_pixel_at": [int(v) for v in np.unravel_index(np.argmax(np.where(root, diff, -1e9)), diff.shape)[::-1]],
    "root_pale_pixels": int((root & (diff > 20)).sum()),
    "root_core_pixels": int(core.sum()),
    "root_core_palest_pixel": float(diff[core].max()) if core.any() else None,
    "root_palest": float(tone[root].max()) if root.any() else None,
    "root_mean_diff": float(diff[root].mean()) if root.any() else None,
}
# The difference as a picture: grey 128 is equal, lighter is paler than the scan.
vis = bpy.data.images.new("diff", rw, rh)
d = np.clip(128 + 4 * diff, 0, 255) / 255.0
d = np.where(ink, d, 1.0)
rgba = np.dstack([d, d, np.where(root, 1.0, d), np.ones_like(d)])[::-1]
vis.pixels.foreach_set(rgba.astype(np.float32).ravel())
vis.filepath_raw = os.path.join(png_dir, "rest-diff.png")
vis.file_format = "PNG"
vis.save()

# The replay against the arrival map, cell by cell.
timing = list(scene["sumie_replay"])
arrival_path = os.path.join(session, "timing", "arrival.png")
if timing and os.path.isfile(arrival_path):
    f0, v0, f1, v1 = timing
    arrival = np.rint(read_png(arrival_path)[..., 0] * 65535).astype(np.int64)
    ch, cw = arrival.shape
    scale = int(round(sw / cw))
    # A cell is the plant's where most of its scan pixels are the plant's ink.
    padded = np.zeros((ch * scale, cw * scale), dtype=float)
    padded[:sh, :sw] = plant
    plant_cells = padded.reshape(ch, scale, cw, scale).mean(axis=(1, 3)) >= 0.5
    world = scene.world.node_tree.nodes["Background"].inputs["Color"].default_value
    to_srgb = [(12.92 * c if c <= 0.0031308 else 1.055 * c ** (1 / 2.4) - 0.055) for c in world[:3]]
    paper = (to_srgb[0] * 0.299 + to_srgb[1] * 0.587 + to_srgb[2] * 0.114) * 255

    def shown_cells(img):
        """The cells where most of the render's pixels are dark (the camera frames the scan exactly)."""
        h, w = img.shape[:2]
        dark = (grey(img[..., :3]) < paper - 30).astype(float)
        full = np.zeros((ch * scale, cw * scale))
        yi = (np.arange(ch * scale) * h // sh).clip(0, h - 1)
        xi = (np.arange(cw * scale) * w // sw).clip(0, w - 1)
        full[:, :] = dark[yi][:, xi]
        full[sh:, :] = 0
        full[:, sw:] = 0
        return full.reshape(ch, scale, cw, scale).mean(axis=(1, 3)) >= 0.5

    # The replay is judged against the rest frame at the same resolution: which of the ink it
    # shows at rest it shows at each moment. How faithful that ink is to the scan is the rest
    # frame's own measure, above; a pale fringe or a sliver a render pixel wide would otherwise
    # count against the timing at every sample.
    at_rest = shown_cells(render(scene["sumie_rest_frame"], replay_percent,
                                 os.path.join(png_dir, "replay-rest.png")))
    samples = []
    for k, share in enumerate((0.1, 0.3, 0.5, 0.7, 0.9)):
        f = int(round(f0 + share * (f1 - f0)))
        video = v0 + (f - f0) / (f1 - f0) * (v1 - v0)
        shown = shown_cells(render(f, replay_percent, os.path.join(png_dir, "replay-%d.png" % k)))
        arrived = at_rest & plant_cells & (arrival > 0) & (arrival - 1 <= video)
        inter = int((shown & arrived).sum())
        union = int((shown | arrived).sum())
        # Ink shown away from the plant's (a rejected element, say), beyond a cell of its edge.
        near = plant_cells.copy()
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                near |= np.roll(np.roll(plant_cells, dy, 0), dx, 1)
        samples.append({
            "shown_away": int((shown & ~near).sum()),
            "frame": f,
            "video_frame": video,
            "shown_cells": int(shown.sum()),
            "arrived_cells": int(arrived.sum()),
            "iou": inter / union if union else 1.0,
        })
    report["replay"] = {
        "samples": samples,
        "plant_cells": int(plant_cells.sum()),
        "untimed_plant_cells": int((plant_cells & (arrival == 0)).sum()),
        # The rest frame's cells against the plant's, so that a blank render can't pass.
        "rest_iou": int((at_rest & plant_cells).sum()) / max(int((at_rest | plant_cells).sum()), 1),
    }

with open(out_path, "w") as f:
    json.dump(report, f, indent=1)
print("fidelity: wrote " + out_path)
