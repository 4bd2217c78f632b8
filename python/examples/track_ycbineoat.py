#!/usr/bin/env python3
"""Tracks one object through a FoundationPose / YCBInEOAT folder (rgb/, depth/, masks/, cam_K.txt)
with the grcpose Python module, FoundationPose-style: register() on the first frame with its mask,
track_one() on the others. Prints one line per frame: the frame, the 4x4 pose (metres), row-major.

  PYTHONPATH=build/python /usr/bin/python3 python/examples/track_ycbineoat.py SEQUENCE MESH [--generated]

MESH is metric CAD in metres unless --generated (then the scale is estimated from the depth).
"""
import os
import sys

import numpy as np

import grcpose


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    folder, mesh = sys.argv[1], sys.argv[2]
    model = grcpose.ObjectModel.from_mesh(mesh, metric="--generated" not in sys.argv[3:])
    print(f"# object model built in {model.build_seconds:.2f} s", file=sys.stderr)
    est = grcpose.FoundationPose(model)
    K = np.loadtxt(os.path.join(folder, "cam_K.txt"))
    names = sorted(n[:-4] for n in os.listdir(os.path.join(folder, "rgb")) if n.endswith(".png"))
    for i, name in enumerate(names):
        rgb = grcpose.read_rgb(os.path.join(folder, "rgb", name + ".png"))
        depth_path = os.path.join(folder, "depth", name + ".png")
        depth = grcpose.read_depth(depth_path) if os.path.exists(depth_path) else None
        if i == 0:
            mask = grcpose.read_mask(os.path.join(folder, "masks", name + ".png"))
            pose = est.register(K=K, rgb=rgb, depth=depth, ob_mask=mask, iteration=5)
        else:
            pose = est.track_one(rgb=rgb, depth=depth, K=K, iteration=2)
        print(name, " ".join(repr(float(v)) for v in pose.reshape(-1)))


if __name__ == "__main__":
    main()
