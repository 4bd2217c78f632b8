"""The Python module: same poses as `grcpose track`, the FoundationPose facade, bad input, threads."""
import os
import subprocess
import threading
import time

import numpy as np
import pytest

import grcpose
from conftest import BIN, WORK


def frames(folder):
    names = sorted(n[:-4] for n in os.listdir(os.path.join(folder, "rgb")) if n.endswith(".png"))
    K = np.loadtxt(os.path.join(folder, "cam_K.txt"))
    for name in names:
        mask_path = os.path.join(folder, "masks", name + ".png")
        yield (grcpose.read_rgb(os.path.join(folder, "rgb", name + ".png")),
               grcpose.read_depth(os.path.join(folder, "depth", name + ".png")),
               grcpose.read_mask(mask_path) if os.path.exists(mask_path) else None, K)


def track(model, folder):
    tracker = grcpose.Tracker(model, depth="measured")
    return [tracker.step(rgb, depth=depth, mask=mask, K=K) for rgb, depth, mask, K in frames(folder)]


def test_same_poses_as_the_command_line_to_the_last_bit(sequence, model):
    folder, mesh, to_model = sequence
    poses_dir = os.path.join(WORK, "cli_poses")
    subprocess.run([BIN, "track", "--dataset", folder, "--mesh", mesh, "--mesh-to-model", to_model,
                    "--out", os.path.join(WORK, "cli.csv"), "--poses-dir", poses_dir],
                   check=True, capture_output=True)
    results = track(model, folder)
    files = sorted(os.listdir(poses_dir))
    assert len(files) == len(results) == 6
    for r, name in zip(results, files):
        cli = np.array([float(v) for v in open(os.path.join(poses_dir, name)).read().split()])
        assert np.array_equal(r.cam_from_obj.reshape(-1), cli), name
        assert 0.0 <= r.confidence <= 1.0
    assert results[0].mask_source == "given"
    assert all(r.mask_source in ("predicted", "searched") for r in results[1:])
    assert results[1].mask.shape == (240, 320) and results[1].mask.dtype == np.uint8


def test_foundationpose_facade_register_then_track_one(sequence, model):
    folder, _, _ = sequence
    est = grcpose.FoundationPose(model)
    poses = []
    for i, (rgb, depth, mask, K) in enumerate(frames(folder)):
        if i == 0:
            poses.append(est.register(K=K, rgb=rgb, depth=depth, ob_mask=mask, iteration=5))
        else:
            poses.append(est.track_one(rgb=rgb, depth=depth, K=K, iteration=2))
    reference = track(model, folder)  # masks: the first frame's only, as register / track_one
    for p, r in zip(poses, reference):
        assert p.shape == (4, 4) and np.isfinite(p).all()
        assert np.array_equal(p, r.cam_from_obj)
    with pytest.raises(ValueError, match="before register"):
        grcpose.FoundationPose(model).track_one(rgb=rgb, depth=depth, K=K)


def test_bad_input_raises_naming_the_argument(sequence, model):
    folder, _, _ = sequence
    rgb, depth, mask, K = next(frames(folder))
    tracker = grcpose.Tracker(model)
    with pytest.raises(ValueError, match="rgb: dtype must be uint8"):
        tracker.step(rgb.astype(np.float32), depth=depth, K=K)
    with pytest.raises(ValueError, match=r"rgb: shape must be \(H, W, 3\)"):
        tracker.step(rgb[:, :, 0].copy(), depth=depth, K=K)
    with pytest.raises(ValueError, match="depth: dtype must be float32"):
        tracker.step(rgb, depth=depth.astype(np.float64), K=K)
    with pytest.raises(ValueError, match="depth: shape"):
        tracker.step(rgb, depth=depth[:10].copy(), K=K)
    with pytest.raises(ValueError, match="mask: shape"):
        tracker.step(rgb, depth=depth, mask=np.zeros((3, 3), np.uint8), K=K)
    bad_k = K.copy()
    bad_k[0, 0] = np.nan
    with pytest.raises(ValueError, match="K: has non-finite entries"):
        tracker.step(rgb, depth=depth, K=bad_k)
    with pytest.raises(ValueError, match="K: must be a 3x3"):
        tracker.step(rgb, depth=depth, K=np.eye(4))
    with pytest.raises(ValueError, match="depth: must be 'measured'"):
        grcpose.Tracker(model, depth="lidar")
    with pytest.raises(grcpose.InputError, match="no_such.ply"):
        grcpose.ObjectModel.from_mesh("/no/where/no_such.ply")
    with pytest.raises(grcpose.InputError):
        grcpose.read_rgb(os.path.join(folder, "cam_K.txt"))
    # The tracker still works after rejected frames, and bool masks are accepted.
    r = tracker.step(rgb, depth=depth, mask=mask > 0, K=K)
    assert np.isfinite(r.cam_from_obj).all()
    # Non-contiguous views are copied, not viewed past their lifetime.
    r = tracker.step(rgb[:, :, ::-1][:, :, ::-1], depth=np.asfortranarray(depth), mask=mask.T.T, K=K)
    assert np.isfinite(r.cam_from_obj).all()


def test_two_threads_with_one_shared_model_match_sequential_runs(sequence, model):
    folder, _, _ = sequence
    sequential = [[r.cam_from_obj for r in track(model, folder)] for _ in range(2)]
    out = [None, None]

    def run(i):
        out[i] = [r.cam_from_obj for r in track(model, folder)]

    threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for i in range(2):
        assert all(np.array_equal(a, b) for a, b in zip(out[i], sequential[i]))


def test_finish_and_call_overhead(sequence, model):
    folder, _, _ = sequence
    overhead = {}
    for bgr in (False, True):
        tracker = grcpose.Tracker(model)
        overhead[bgr] = []
        for rgb, depth, mask, K in frames(folder):
            image = np.ascontiguousarray(rgb[:, :, ::-1]) if bgr else rgb
            t0 = time.perf_counter()
            r = tracker.step(image, depth=depth, mask=mask, K=K, bgr=bgr)
            overhead[bgr].append(time.perf_counter() - t0 - r.seconds)
        seq = tracker.finish()
        assert len(seq["smoothed"]) == 6 and all(np.isfinite(p).all() for p in seq["viterbi"])
    # Reported (not asserted): Python call overhead per step beyond the C++ Step, at 320x240.
    print(f"\ngrcpose python step overhead: median {1e3 * float(np.median(overhead[False])):.3f} ms "
          f"(RGB in), {1e3 * float(np.median(overhead[True])):.3f} ms (BGR in, no colour copy)")
