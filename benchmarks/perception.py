"""Per-stage timing of the monitor's perception chain on one core, in CPU time.

Run: ``python benchmarks/perception.py [--runs N]``. Renders one analytic tabletop scene per
resolution, then times capture + alignment through the RealSense software device, the tabletop
detector, YOLO decode + NMS (on a synthetic YOLOv8 output; no network inference), the depth
cuboid fit and the monocular fit, and the frames per second of the depth and monocular chains.

The machine may be shared, so times are process CPU time (``time.process_time``: every thread
of this process, librealsense's included), the median over the runs, with one thread for
OpenCV, OpenMP and BLAS (set here before numpy loads) and the process pinned to one core.
Contention still inflates CPU time (caches, memory bandwidth), and a shared VM's speed drifts
by 2-3x between minutes, so a fixed reference workload (a 848x480 Gaussian blur and
deprojection, numpy/OpenCV) is timed in turn with the chains, round by round, and every chain is
also printed in units of it (the median of its per-round ratios): that ratio is what to compare
between machines and runs. The frames per second are medians over the rounds, with their
interquartile range at 848x480.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy loads: one thread, as on the robot's one core

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from drivers.camera_types import CameraIntrinsics  # noqa: E402
from drivers.hardware.software_camera import SoftwareCamera  # noqa: E402
from drivers.perception.cuboid_depth import DepthCuboidEstimator  # noqa: E402
from drivers.perception.cuboid_monocular import MonocularCuboidEstimator  # noqa: E402
from drivers.perception.tabletop_detector import TabletopDetector  # noqa: E402
from drivers.perception.yolo_onnx import Letterbox, decode, letterbox  # noqa: E402
from sim_stubs.sim.analytic_scene import Box, Cylinder, TableScene, d435_depth_rms_m  # noqa: E402

DEPTH_TARGET_FPS = 60.0
MONO_TARGET_FPS = 30.0
N = 60


def _time(fn, n=None):
    """Median process CPU time of one call, seconds."""
    n = n or N
    fn()  # warm-up
    times = []
    for _ in range(n):
        t = time.process_time()
        fn()
        times.append(time.process_time() - t)
    return float(np.median(times))


def _interleaved(fns: dict, n=None) -> dict:
    """Process CPU time of each call, seconds, the functions called in turn ``n`` times: on a
    machine whose speed drifts from minute to minute, each round compares them at one speed."""
    n = n or N
    for fn in fns.values():
        fn()  # warm-up
    times = {k: [] for k in fns}
    for _ in range(n):
        for k, fn in fns.items():
            t = time.process_time()
            fn()
            times[k].append(time.process_time() - t)
    return {k: np.array(v) for k, v in times.items()}


def _reference_work():
    """A fixed numpy/OpenCV workload (848x480 blur + deprojection): the machine's speed."""
    rng = np.random.default_rng(1)
    z = rng.uniform(0.5, 1.5, (480, 848)).astype(np.float32)
    u = np.arange(848, dtype=np.float32)[None, :]
    v = np.arange(480, dtype=np.float32)[:, None]

    def work():
        b = cv2.GaussianBlur(z, (5, 5), 1.0)
        return np.stack([(u - 424) / 600 * b, (v - 240) / 600 * b, b], -1).sum()

    return work


def _yolo_output(rng):
    out = np.zeros((1, 84, 8400), np.float32)
    out[0, :4] = rng.uniform(0, 640, (4, 8400))
    out[0, 2:4] = rng.uniform(10, 120, (2, 8400))
    out[0, 4:] = rng.uniform(0, 0.2, (80, 8400))  # background anchors below threshold
    hot = rng.choice(8400, 60, replace=False)
    out[0, 4 + rng.integers(0, 80, 60), hot] = rng.uniform(0.3, 0.95, 60)
    return out


def bench(width, height, fx):
    intr = CameraIntrinsics(fx, fx, width / 2, height / 2, width, height)
    pitch = math.radians(35)
    scene = TableScene(intr, camera_height_m=math.sin(pitch), pitch_rad=pitch)
    x = math.cos(pitch)
    box = Box(x, 0.05, 0.20, 0.12, 0.10, math.radians(30))
    colour, depth = scene.render([box, Cylinder(x + 0.1, -0.2, 0.04, 0.12)])
    rng = np.random.default_rng(0)
    depth = (depth + rng.standard_normal(depth.shape) * d435_depth_rms_m(depth, fx)).astype(np.float32)
    cam = SoftwareCamera(intr)
    cap = cam.capture().start()
    stamp = [0.0]

    def capture():
        stamp[0] += 1 / 30
        cam.push(colour, depth, stamp[0])
        return cap.read()

    rows = {}
    rows["capture + align (software device)"] = _time(capture)
    frame = capture()
    tabletop = TabletopDetector()
    rows["tabletop detector (plane RANSAC + clusters)"] = _time(lambda: tabletop.detect(frame))
    dets = tabletop.detect(frame)
    det = min(dets, key=lambda d: d.box.x1_px)  # the box (left of the cylinder)
    yolo_out = _yolo_output(rng)
    lb = Letterbox(1.0, 0.0, 0.0)
    rows["YOLO letterbox + blob (640x640)"] = _time(
        lambda: cv2.dnn.blobFromImage(letterbox(colour)[0], 1 / 255, swapRB=True)
    )
    rows["YOLO decode + NMS (v8, 8400x84)"] = _time(
        lambda: lb.to_image(decode(yolo_out, "yolov8")[0], width, height)
    )
    depth_est = DepthCuboidEstimator()
    rows["depth cuboid fit (own ring RANSAC)"] = _time(lambda: depth_est.fit(frame, det))
    rows["depth cuboid fit (detector's plane)"] = _time(
        lambda: depth_est.fit(frame, det, plane=tabletop.last_plane)
    )
    mono = MonocularCuboidEstimator(scene.support_plane())
    rows["monocular cuboid fit"] = _time(lambda: mono.fit(frame, det))
    n_prop = mono.fit(frame, det).info["n_proposals"]

    def depth_chain():
        f = capture()
        d = tabletop.detect(f)
        return [depth_est.fit(f, x, plane=tabletop.last_plane) for x in d[:1]]  # plane shared per frame

    def mono_chain():
        f = capture()
        decode(yolo_out, "yolov8")
        return mono.fit(f, det)

    t = _interleaved({"ref": _reference_work(), "depth": depth_chain, "mono": mono_chain})
    cap.stop()
    chains = {
        k: {
            "fps": 1.0 / np.median(t[k]),
            "fps_iqr": tuple(1.0 / np.percentile(t[k], (75, 25))),
            "ref_units": float(np.median(t[k] / t["ref"])),
        }
        for k in ("depth", "mono")
    }
    return rows, n_prop, chains, float(np.median(t["ref"]))


def main(argv=None):
    global N
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--runs", type=int, default=N, help="timed calls per stage (median reported)")
    N = p.parse_args(argv).runs
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    cv2.setNumThreads(1)
    results = {res: bench(*res) for res in ((640, 480, 615.0), (848, 480, 607.0))}
    names = list(next(iter(results.values()))[0])
    print(
        f"Perception per-frame process CPU time, ms (1 core, 1 thread, OpenCV {cv2.__version__}, "
        f"median of {N} runs)"
    )
    print(f"{'stage':48s}" + "".join(f"{f'{w}x{h}':>12s}" for w, h, _ in results))
    for name in names:
        print(f"{name:48s}" + "".join(f"{r[0][name] * 1000:12.2f}" for r in results.values()))
    print(
        f"{'monocular time per proposal (us)':48s}"
        + "".join(f"{r[0]['monocular cuboid fit'] / r[1] * 1e6:12.1f}" for r in results.values())
    )
    print(f"{'monocular proposals per fit':48s}" + "".join(f"{r[1]:12d}" for r in results.values()))
    print()
    print(
        "Chains, each run's calls interleaved with the reference workload (848x480 blur + "
        "deprojection), so that both see the machine at one speed"
    )
    print(
        f"{'chain':48s}"
        + "".join(f"{f'{w}x{h}':>12s}" for w, h, _ in results)
        + f"{'target':>10s}{'ratio@848':>11s}{'IQR@848':>16s}"
    )
    r848 = results[(848, 480, 607.0)][2]
    for key, label, target in (
        ("depth", "depth chain fps (capture+tabletop+fit)", DEPTH_TARGET_FPS),
        ("mono", "monocular chain fps (capture+decode+mono fit)", MONO_TARGET_FPS),
    ):
        lo, hi = r848[key]["fps_iqr"]
        print(
            f"{label:48s}"
            + "".join(f"{r[2][key]['fps']:12.1f}" for r in results.values())
            + f"{target:10.0f}{r848[key]['fps'] / target:11.2f}{f'{lo:.1f}-{hi:.1f}':>16s}"
        )
    print()
    print(
        "reference workload, ms CPU in this run: "
        + ", ".join(f"{r[3] * 1000:.2f} ({w}x{h} rounds)" for (w, h, _), r in results.items())
    )
    print(
        f"{'chain frame time in reference units':48s}" + "".join(f"{f'{w}x{h}':>12s}" for w, h, _ in results)
    )
    print(f"{'depth chain':48s}" + "".join(f"{r[2]['depth']['ref_units']:12.2f}" for r in results.values()))
    print(
        f"{'monocular chain':48s}" + "".join(f"{r[2]['mono']['ref_units']:12.2f}" for r in results.values())
    )


if __name__ == "__main__":
    main()
