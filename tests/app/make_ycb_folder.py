#!/usr/bin/env python3
"""Turns scene 0, object 1 of a synthetic BOP dataset into a FoundationPose / YCBInEOAT folder:
rgb/ and depth/ (links), masks/ (mask_visib renamed; only the first frame's with --first-mask-only),
cam_K.txt. Usage: make_ycb_folder.py BOP_DATASET OUT_DIR [--first-mask-only]"""
import json
import os
import shutil
import sys


def make(dataset, out, first_mask_only=False):
    scene = os.path.join(dataset, "test", "000000")
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(os.path.join(out, "masks"))
    os.symlink(os.path.abspath(os.path.join(scene, "rgb")), os.path.join(out, "rgb"))
    os.symlink(os.path.abspath(os.path.join(scene, "depth")), os.path.join(out, "depth"))
    cameras = json.load(open(os.path.join(scene, "scene_camera.json")))
    gt = json.load(open(os.path.join(scene, "scene_gt.json")))
    first = min(cameras, key=int)
    k = cameras[first]["cam_K"]
    with open(os.path.join(out, "cam_K.txt"), "w") as f:
        for r in range(3):
            f.write(" ".join(repr(float(v)) for v in k[3 * r:3 * r + 3]) + "\n")
    for im in sorted(cameras, key=int):
        if first_mask_only and im != first:
            continue
        index = next(g for g, inst in enumerate(gt[im]) if inst["obj_id"] == 1)
        shutil.copy(os.path.join(scene, "mask_visib", f"{int(im):06d}_{index:06d}.png"),
                    os.path.join(out, "masks", f"{int(im):06d}.png"))


if __name__ == "__main__":
    make(sys.argv[1], sys.argv[2], "--first-mask-only" in sys.argv[3:])
