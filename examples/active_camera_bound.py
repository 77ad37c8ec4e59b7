"""A privileged bound on what head control can gain (``docs/active.md``, "What the gutmann
error stands on"): the sweep's episodes with an all-round camera that sees every pole in range
in every frame, at the scenario's frame rate and noise, against the sweep's own camera, on
the same seeds (EKF-SLAM with matched noise, as ``slam-env active compare``).

Every frame of a head camera is a subset of the all-round camera's frame, so its detection
count per camera-second is at most the all-round one's. The script also prints the most any
pan could see: the largest number of poles in range inside one field of view within the pan
limits, frame by frame along the sweep's true route, times the frame rate and the detection
probability. ``--detection-probability P`` thins the all-round camera to that rate (every pole
in every direction, but no more detections than the best head could collect);
``--round-until S`` keeps it only for the first S seconds, the scenario's camera (and the
sweep) after them, to show when the extra sight counts. Beside the errors, the estimator's
own position sd (mean over steps) and landmark sd (final), which need no truth and vary little
between seeds.

Not a controller and not shipped as a baseline: it changes the camera, which no scenario can.

    python examples/active_camera_bound.py --scenario gutmann --seeds 8 [--first-seed 0]
        [--detection-probability 0.1673] [--round-until 42] [--workers 2]
"""

from __future__ import annotations

import argparse
import concurrent.futures
import math

import gymnasium as gym
import numpy as np

import scenarios
import slam_env
from slam_env import landmark_camera, sensors
from slam_env.active import compare, controllers
from slam_env.se2 import wrap_angles

SECTORS = 3
"""The all-round camera: each frame taken along three axes 120 deg apart, 120 deg wide."""
_HEAD_CAPTURE = (sensors.Camera.capture, landmark_camera.LandmarkCamera.capture)
"""The package's own frame capture of each camera class, which the all-round one repeats."""


def _all_round(capture, until: float, head_fov: float):
    """``capture`` repeated over SECTORS sectors of 360/SECTORS deg before ``until`` [s], the
    head's own frame (``head_fov`` [rad] wide) after it."""
    sector_tan = math.tan(math.pi / SECTORS) ** 2
    head_tan = math.tan(0.5 * head_fov) ** 2

    def every_direction(self, x, y, theta, pan, time, noise, motion=None):
        if time >= until:
            self._tan_half_fov_squared = head_tan
            capture(self, x, y, theta, pan, time, noise, motion)
            return
        self._tan_half_fov_squared = sector_tan
        for sector in range(SECTORS):
            capture(self, x, y, theta, pan + sector * 2.0 * math.pi / SECTORS, time, noise, motion)

    return every_direction


def _episode(
    scenario: str, seed: int, camera: str, probability: float | None, until: float
) -> tuple[float, ...]:
    """(mean robot error [m], final landmark error [m], detections per camera-second, own
    position sd [m], own landmark sd [m]) of the sweep on ``seed`` with ``camera``: "head"
    (the scenario's) or "round" (all-round until ``until`` [s], at detection probability
    ``probability`` or the scenario's)."""
    overrides: dict[str, float | int] = {}
    if camera == "round":
        # patched in this worker process only, and put back for a head episode after it
        fov = scenarios.load(scenario).sensor.fov
        sensors.Camera.capture = _all_round(_HEAD_CAPTURE[0], until, fov)
        landmark_camera.LandmarkCamera.capture = _all_round(_HEAD_CAPTURE[1], until, fov)
        overrides = {"sensor.max_detections": 256}
        if probability is not None:
            overrides["sensor.detection_probability"] = probability
    else:
        sensors.Camera.capture, landmark_camera.LandmarkCamera.capture = _HEAD_CAPTURE
    r, _ = compare.run_episode(scenario, "sweep", seed, overrides=overrides)
    return (
        r.robot_error_mean,
        r.landmark_error_final,
        r.detections_per_camera_second,
        r.position_sd_mean,
        r.landmark_sd_final,
    )


def most_a_head_could_see(scenario: str, seed: int) -> float:
    """Detections per camera-second of an ideal pan on the sweep's true route of ``seed``: per
    step, the most poles in range within one field of view whose axis is within the pan limits,
    times frame rate and detection probability (slew, occlusion and misses ignored)."""
    env = gym.make(slam_env.ACTIVE_ENV_ID, scenario=scenario, control="gait", observation="raw")
    active = env.unwrapped
    _, info = env.reset(seed=seed)
    pilot = controllers.Sweep()
    pilot.reset(active, seed)
    sensor = active.scenario.sensor
    poles = np.asarray(active.world.geometry.pole_positions)
    pans = np.linspace(-active.pan_limit, active.pan_limit, 181)
    counts = []
    while True:
        x, y, theta = info["pose"]
        delta = poles - (x, y)
        bearings = np.arctan2(delta[:, 1], delta[:, 0]) - theta
        in_range = np.hypot(delta[:, 0], delta[:, 1]) <= sensor.max_range
        inside = np.abs(wrap_angles(bearings[None, :] - pans[:, None])) <= 0.5 * sensor.fov
        counts.append(int((inside & in_range[None]).sum(axis=1).max()))
        _, _, terminated, truncated, info = env.step(pilot(None, info))
        if terminated or truncated:
            break
    env.close()
    return float(np.mean(counts)) * sensor.frame_rate * sensor.detection_probability


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="gutmann")
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--detection-probability", type=float, default=None)
    parser.add_argument("--round-until", type=float, default=math.inf, metavar="S")
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_args()
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    cameras = [("head", None), ("round", None)]
    if args.detection_probability is not None:
        cameras.append(("round", args.detection_probability))
    jobs = [
        (args.scenario, seed, camera, p, args.round_until)
        for camera, p in cameras
        for seed in seeds
    ]
    with concurrent.futures.ProcessPoolExecutor(args.workers) as pool:
        figures = list(pool.map(_episode, *zip(*jobs, strict=True)))
        ideal = list(pool.map(most_a_head_could_see, [args.scenario] * len(seeds), seeds))
    table = np.array(figures).reshape(len(cameras), len(seeds), 5)
    print(
        f"{args.scenario}, sweep, ekf, seeds {seeds[0]}-{seeds[-1]}; the most a pan could see: "
        f"{np.mean(ideal):.1f} detections per camera-second"
    )
    print(f"{'camera':40s} robot [mm] landmark [mm] det/cam-s own sd [mm]  ratio better")
    for (camera, p), rows in zip(cameras, table, strict=True):
        ratio = rows[:, 0] / table[0, :, 0]
        name = "head (the sweep)" if camera == "head" else "all-round"
        name += "" if p is None or camera == "head" else f", detection p {p:g}"
        if camera == "round" and math.isfinite(args.round_until):
            name += f", first {args.round_until:g} s"
        own = f"{1e3 * rows[:, 3].mean():.2f}/{1e3 * rows[:, 4].mean():.2f}"
        print(
            f"{name:40s} {1e3 * rows[:, 0].mean():10.2f} {1e3 * rows[:, 1].mean():13.2f} "
            f"{rows[:, 2].mean():9.1f} {own:>11} {ratio.mean():6.3f} "
            f"{int((ratio < 1).sum()):3d}/{len(seeds)}"
        )


if __name__ == "__main__":
    main()
