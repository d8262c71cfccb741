"""Per-frame cost of the embedded simulation's camera, pinned to one core.

Run: ``python benchmarks/sim_render.py [--no-malloc-tuning]``. For the paper_lab scene seen by
the monitor's camera 1 m from the bottle (bearings swept around it), times at 424x240, 640x480
and 848x480:

* render: the noisy RGB-D ray cast alone (:class:`sim_stubs.sim.rgbd_renderer.RGBDRenderer`);
* read: :meth:`SimCamera.read`, i.e. render + pyrealsense2 software device + syncer + ``rs.align``;
* chain: read + :class:`SimLabelDetector` + the production depth cuboid estimator on the bottle.

``--no-malloc-tuning`` leaves glibc's malloc as it is (see
:func:`sim_stubs.sim.rgbd_renderer.keep_freed_memory`).
"""

from __future__ import annotations

import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402

from drivers.messages import Pose  # noqa: E402
from drivers.perception.cuboid_estimator import make_estimator  # noqa: E402
from sim_stubs.sim.camera import SimCamera, SimLabelDetector, camera_in_world, support_plane  # noqa: E402
from sim_stubs.sim.rgbd_renderer import RGBDRenderer  # noqa: E402
from sim_stubs.sim.scene import load_scene  # noqa: E402

SCENE = os.path.join(
    os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "sim_stubs", "scenes", "paper_lab.yaml"
)
#: sites/sim_lab.yaml's monitor camera_to_base.
CAMERA_TO_BASE = Pose(frame_id="monitor/base", x_m=0.10, z_m=0.45, roll_rad=-1.5707963, yaw_rad=-1.5707963)
#: (width_px, height_px, fx_px): D435 colour-aligned modes.
MODES = ((424, 240, 223.5), (640, 480, 385.0), (848, 480, 447.0))
N = 150


def _views(target_m: np.ndarray, n: int) -> list[np.ndarray]:
    """Monitor camera poses 1 m from the target, bearings swept over 0..180 deg."""
    out = []
    for k in range(n):
        b = math.pi / 2 + math.radians(180.0 * k / n - 90.0)
        d = 1.0 + CAMERA_TO_BASE.x_m
        base = Pose(
            frame_id="map",
            x_m=target_m[0] + d * math.cos(b),
            y_m=target_m[1] + d * math.sin(b),
            yaw_rad=b + math.pi,
        )
        out.append(camera_in_world(base, CAMERA_TO_BASE))
    return out


def _ms(fn, n: int) -> tuple[float, float]:
    """Median and 10th-percentile wall time of ``fn(k)`` over k = 0..n-1, milliseconds (after 5
    warm-up calls); on a shared machine the 10th percentile is the better estimate of cost."""
    for k in range(5):
        fn(k)
    ts = []
    for k in range(n):
        t0 = time.perf_counter()
        fn(k)
        ts.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(ts)), 1e3 * float(np.percentile(ts, 10))


def bench(scene, width: int, height: int, fx: float, tune: bool) -> dict[str, tuple[float, float]]:
    cam_cfg = scene.camera.model_copy(
        update={
            "width_px": width,
            "height_px": height,
            "fx_px": fx,
            "fy_px": fx,
            "cx_px": width / 2,
            "cy_px": height / 2,
        }
    )
    sc = scene.model_copy(update={"camera": cam_cfg})
    states = sc.initial_states()
    bottle = sc.object_centre_m("bottle")
    views = _views(bottle, N)
    renderer = RGBDRenderer(sc, tune_malloc=tune)
    rng = np.random.default_rng(0)
    out = {"render": _ms(lambda k: renderer.render(states, views[k % N], rng), N)}
    pose = {"k": 0}

    def snapshot():
        return states, views[pose["k"] % N], 1.0 + pose["k"] / 30

    with SimCamera(sc, snapshot, renderer=renderer) as cam:
        det = SimLabelDetector(cam, min_pixels=max(20, int(100 * width * height / (848 * 480))))

        def read(k):
            pose["k"] = k
            cam.read()

        out["read"] = _ms(read, N)

        def chain(k):
            pose["k"] = k
            f = cam.read()
            est = make_estimator(
                "depth",
                plane=support_plane(views[k % N], sc.tables[0].height_m),
                min_points=max(20, int(80 * width * height / (848 * 480))),
            )
            for d in det.detect(f, "bottle")[:1]:
                est.estimate(f, d)

        out["chain"] = _ms(chain, N)
    return out


def main() -> None:
    tune = "--no-malloc-tuning" not in sys.argv[1:]
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    scene = load_scene(SCENE)
    print(
        f"paper_lab, monitor camera 1 m from the bottle, {N} views, one core, malloc tuning "
        f"{'on' if tune else 'off'}"
    )
    print("ms/frame as median (10th percentile); frames/s from the median")
    print(
        f"{'mode':>9} | {'render ms':>13} | {'read ms':>13} | {'chain ms':>13} | "
        f"{'render fps':>10} | {'read fps':>8} | {'chain fps':>9}"
    )
    for w, h, fx in MODES:
        r = bench(scene, w, h, fx, tune)
        cells = " | ".join(f"{r[k][0]:5.2f} ({r[k][1]:5.2f})" for k in ("render", "read", "chain"))
        fps = " | ".join(f"{1e3 / r[k][0]:{n}.0f}" for k, n in (("render", 10), ("read", 8), ("chain", 9)))
        print(f"{w:>4}x{h:<4} | {cells} | {fps}")


if __name__ == "__main__":
    main()
