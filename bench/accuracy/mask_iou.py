#!/usr/bin/env python3
"""IoU of the masks grcpose used (--masks-out) against a BOP dataset's true visible masks.

Usage: mask_iou.py DATASET MASKS_OUT [--split test] [--json OUT.json]
Prints one line per (scene, object): mean IoU over frames where either mask is non-empty, the
fraction of frames with IoU >= 0.5, and the frame count. Only the standard library is used (a
small PNG decoder for 8-bit grey, non-interlaced images, which is what grcpose and BOP write).
"""
import argparse
import json
import os
import struct
import sys
import zlib


def read_grey_png(path):
    data = open(path, "rb").read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(f"{path}: not a PNG")
    pos, idat, width, height = 8, b"", 0, 0
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            width, height, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            if depth != 8 or colour != 0 or interlace != 0:
                raise ValueError(f"{path}: only 8-bit grey non-interlaced PNGs are supported")
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    raw = zlib.decompress(idat)
    rows, prev = [], bytearray(width)
    for y in range(height):
        f = raw[y * (width + 1)]
        line = bytearray(raw[y * (width + 1) + 1:(y + 1) * (width + 1)])
        for x in range(width):
            a = line[x - 1] if x else 0
            b = prev[x]
            c = prev[x - 1] if x else 0
            if f == 1:
                line[x] = (line[x] + a) & 255
            elif f == 2:
                line[x] = (line[x] + b) & 255
            elif f == 3:
                line[x] = (line[x] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return width, height, b"".join(rows)


def iou(a, b):
    inter = sum(1 for x, y in zip(a, b) if x and y)
    union = sum(1 for x, y in zip(a, b) if x or y)
    return None if union == 0 else inter / union


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dataset")
    ap.add_argument("masks_out")
    ap.add_argument("--split", default="test")
    ap.add_argument("--json")
    args = ap.parse_args()
    per_track = {}
    for name in sorted(os.listdir(args.masks_out)):
        if not name.endswith(".png"):
            continue
        scene, obj, im = (int(v) for v in name[:-4].split("_"))
        scene_dir = os.path.join(args.dataset, args.split, f"{scene:06d}")
        gt = json.load(open(os.path.join(scene_dir, "scene_gt.json")))
        index = next((g for g, inst in enumerate(gt.get(str(im), [])) if inst["obj_id"] == obj), None)
        if index is None:
            continue
        _, _, used = read_grey_png(os.path.join(args.masks_out, name))
        _, _, truth = read_grey_png(os.path.join(scene_dir, "mask_visib", f"{im:06d}_{index:06d}.png"))
        value = iou(used, truth)
        if value is not None:
            per_track.setdefault((scene, obj), []).append(value)
    summary = []
    for (scene, obj), values in sorted(per_track.items()):
        mean = sum(values) / len(values)
        good = sum(v >= 0.5 for v in values) / len(values)
        summary.append({"scene_id": scene, "obj_id": obj, "mean_iou": mean, "iou_at_0.5": good,
                        "frames": len(values)})
        print(f"scene {scene} obj {obj}: mean IoU {mean:.3f}, IoU>=0.5 on {100 * good:.0f}% of "
              f"{len(values)} frames")
    if summary:
        overall = sum(s["mean_iou"] * s["frames"] for s in summary) / sum(s["frames"] for s in summary)
        print(f"all: mean IoU {overall:.3f}")
    if args.json:
        json.dump(summary, open(args.json, "w"), indent=1)


if __name__ == "__main__":
    sys.exit(main())
