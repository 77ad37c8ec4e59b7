"""``AiboFieldEnv``: the simulated AIBO field as a Gymnasium environment, and its entry point
``make_env`` (registered as ``slam_env/AiboField-v0`` by ``import slam_env``)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit

import estimators
import scenarios
from scenarios import Scenario
from scenarios.schema import PAN_LIMIT_DEG
from slam_env import render
from slam_env.errors import EnvArgumentError, InvalidActionError
from slam_env.field import FieldGeometry, MarkerTracker
from slam_env.landmark_camera import make_camera
from slam_env.odometry_errors import make_odometer
from slam_env.physics import World
from slam_env.rays import ray_codes
from slam_env.se2 import wrap_angle
from slam_env.sensors import CommandedHead, Detections, HeadSchedule, NoiseSource, twist_motion

#: Relative slack on the action bounds, so that float32 actions at a bound are accepted (and
#: clipped) rather than rejected for the rounding of the bound to float32.
_ACTION_SLACK = 1e-6
#: The components of a legged robot's action, for error messages.
_LEGGED_ACTION = "forward m/s, sideways m/s, turn rad/s"


class AiboFieldEnv(gym.Env):
    """
    ## Description

    A Sony AIBO ERS-210 walks a RoboCup field (the Gutmann & Fox set-up of de Bos, 2011,
    ch. 4) while its head swings the camera from side to side; its vision system reports the
    range and bearing of six two-band coloured poles, and its odometry the gait motion it
    walked. The world is a pymunk simulation: the robot is a 0.3 m x 0.15 m, 1.5 kg box that
    walls and poles stop, so bumps change the true motion (which the odometry does not see).
    Everything else (step length, camera rate, noise, detection probability, mirror-twin
    misidentification, the route of the scripted pilot) comes from the scenario
    (``scenarios/*.toml``, documented in ``docs/scenarios.md``). A scenario may also define any
    rectangular field with any set of point landmarks, a differential-drive robot instead of
    the legged AIBO, and the error models real robots show (odometry scale errors per motion
    kind, time-correlated odometry noise, gaps in the odometry, range biases per landmark,
    heavy-tailed outliers, false detections, detection probability falling with range;
    ``docs/simulator.md``, "Error models"), none of which the shipped scenarios use.

    This is an estimation testbed: observations feed SLAM estimators, the info holds the ground
    truth. ``slam_env.autopilot(env)`` drives the scenario's route.

    ## Action Space

    ``Box(3,)`` float64: forward speed [m/s], sideways speed [m/s] (positive to the left) and
    turn rate [rad/s] (counter-clockwise), in the robot's frame, within the scenario's
    symmetric gait limits ``[-gait.max_forward, gait.max_forward]`` and so on; for a
    differential-drive robot (``robot.kind = "differential"``), which cannot move sideways,
    ``Box(2,)``: forward speed and turn rate. An action of the wrong shape or dtype (complex,
    object, text), with NaN or infinite values or outside the limits raises
    ``slam_env.InvalidActionError``.

    The head is not part of the action. It sweeps on the scenario's schedule
    (``head.mode = "sweep"``, the default) or, with ``head.mode = "commanded"``, slews toward
    the pan last given to ``env.unwrapped.point_head(target)`` at ``head.pan_speed`` (at most
    the ERS-210's 3.011 rad/s) within +-89.6 deg, starting at ``head.start_pan_deg``: the
    ``slam_env/AiboActive-v0`` task (``slam_env.active``) points it so.

    ## Observation Space

    ``Dict`` with K = ``sensor.max_detections`` fixed slots:

    | key | shape, dtype | meaning |
    | --- | --- | --- |
    | ``odometry`` | (3,) float64 | measured (dx, dy [m], dtheta [rad]), previous pose's frame |
    | ``range`` | (K,) float64 | measured range [m] from the robot at the end of the step |
    | ``bearing`` | (K,) float64 | measured bearing [rad], robot frame at the end of the step |
    | ``signature`` | (K,) int64 | the pole id the vision system reports, -1 = unidentified |
    | ``valid`` | (K,) int8 | 1 where the slot holds a detection |
    | ``head_pan`` | (1,) float64 | head pan angle [rad] at the end of the step |
    | ``odometry_extra_variance`` | (3,) float64 | gaps only: extra variance [m^2, m^2, rad^2] |

    Bearings are wrapped to (-pi, pi], head angle accounted for. Slots fill in camera-frame
    order; empty slots hold range 0, bearing 0, signature -1, valid 0. The reset observation has
    zero odometry and the detections of the camera frame at time 0. ``odometry_extra_variance``
    (``estimators.ODOMETRY_EXTRA_VARIANCE``, which the estimators honour) is nonzero on the
    steps in a gap of the odometry records only.

    Motion compensation: where a step holds several camera frames, each detection is
    re-expressed from its frame's pose to the step's end pose with the commanded gait motion,
    so range and bearing are relative to ``info["pose"]`` as the estimators assume
    (``sensor.motion_compensation = false`` keeps them relative to ``info["detection_pose"]``);
    see ``docs/simulator.md``, "Motion compensation". The odometry is the gait motion walked
    over the step: the previous command for one physics substep (the body's lag), then this
    step's.

    ## Info

    Same keys at every step: ``pose`` (3,) true (x, y, theta) in the field frame at the end of
    the step; ``time`` [s]; ``marker``, the index of the marked point reached this step (-1 if
    none; see ``slam_env.field.MarkerTracker``); ``true_signature`` (K,) the id of the pole each
    detection really saw (-1 in empty slots); ``detection_pose`` (K, 3) the true robot pose at
    each detection's camera frame (where the camera was, not the pose the measurement is
    relative to, which is ``pose`` unless motion compensation is off), ``detection_pan`` (K,)
    the head pan then [rad] and ``detection_time`` (K,) that frame's time [s], in
    ``(time - dt, time]`` (0 in empty slots, like the observation's empty slots: select with
    ``valid``. Not NaN, because ``gymnasium.utils.env_checker.check_env`` compares infos with
    ``np.allclose``, for which NaN never equals NaN); ``dropped_detections``, the detections of
    this step that found no free slot of the K (0 unless ``sensor.max_detections`` is smaller
    than what the camera sees in a step). A false detection of the clutter model has
    ``true_signature`` -2. The error models add their ground truth, each key only where its
    model is on: ``detection_range_bias`` (K,) [m], ``detection_outlier`` (K,) int8,
    ``detection_bearing_drift`` (K,) [rad], ``odometry_motion_kind`` (0 stopped, 1 driving, 2
    turning), ``odometry_correlated`` (3,), ``odometry_gap`` (bool), ``odometry_ungapped``
    (3,) and, for command gaps, ``odometry_gap_fraction`` (2,) (``docs/simulator.md``).

    ## Starting State

    The robot stands still at the scenario's ``robot.start_position`` facing
    ``robot.start_heading_deg`` (the same for every seed: the map frame of the estimators is
    this pose), with the head at the pan the schedule gives for time 0; moving occluders start
    where the scenario puts them. The seed drives only the noise: detection draws, range and
    bearing noise, misidentification and odometry slip, and the error models' draws (the
    landmarks' range biases and the Gauss-Markov error's start are drawn at the reset).

    ## Rewards

    Always 0.0: the environment is a testbed for estimation, not a control task.

    ## Episode End

    The episode never terminates (``terminated`` is always False). ``gymnasium.make`` wraps the
    environment in a ``TimeLimit`` of the scenario's ``max_episode_steps`` (8,333 for
    ``gutmann``, 4,000 for ``thesis_synthetic``); to change it, override that key.

    ## Arguments

    ```python
    import gymnasium as gym
    import slam_env

    env = gym.make("slam_env/AiboField-v0", scenario="gutmann",
                   overrides={"sensor.misidentification_rate": 0.1}, render_mode="rgb_array")
    ```

    * ``scenario``: a shipped scenario name (``scenarios.names()``), a path to a TOML file or a
      ``scenarios.Scenario``. Default ``"gutmann"``.
    * ``overrides``: dotted scenario keys and values applied with
      ``Scenario.with_overrides`` (validated like the file).
    * ``render_mode``: None or ``"rgb_array"`` (a top-down picture, (H, W, 3) uint8).

    ``reset(seed=...)`` seeds the one generator all randomness comes from: the same seed and
    actions give bit-identical observations. ``reset`` takes no options.

    ## Version History

    * v0: initial version; detections reported at the end of the step (motion compensation),
      odometry with the gait's one-substep lag, ``info["detection_time"]``,
      ``info["dropped_detections"]``.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: str | Path | Scenario = "gutmann",
        overrides: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise EnvArgumentError(
                f"render_mode: expected None or 'rgb_array', got {render_mode!r}"
            )
        self.scenario = scenarios.resolve(scenario, overrides, error=EnvArgumentError)
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / self.scenario.dt}
        scenario = self.scenario
        self.geometry = FieldGeometry(scenario)
        self._world = World(scenario)
        self._head = (
            CommandedHead(scenario) if scenario.head.mode == "commanded" else HeadSchedule(scenario)
        )
        self._camera = make_camera(scenario, self.geometry, self._world)
        self._odometer = make_odometer(scenario)
        self._markers = MarkerTracker(self.geometry)
        self._dt = scenario.dt
        self._substeps = scenario.physics.substeps
        self._substep = scenario.substep
        self._substeps_per_frame = scenario.substeps_per_frame
        self._compensate = scenario.sensor.motion_compensation
        self._has_extra_info = bool(self._camera.extra_info() or self._odometer.extra_info())
        extra_variance_limit = self._odometer.extra_variance_limit
        self._has_extra_variance = extra_variance_limit is not None
        self._limits = scenario.action_limits
        self._slack_limits = tuple(limit * (1.0 + _ACTION_SLACK) for limit in self._limits)

        capacity = self._camera.capacity
        odometry_limits = np.array(self._odometer.limits)
        pan_limit = math.radians(PAN_LIMIT_DEG)
        # A differential-drive base has no sideways motion, so its action has none either
        # (a Box bound to [0, 0] would be a degenerate dimension).
        self._unicycle = scenario.robot.kind == "differential"
        action_limits = np.array(self._limits)[[0, 2] if self._unicycle else [0, 1, 2]]
        self.action_space = spaces.Box(low=-action_limits, high=action_limits, dtype=np.float64)
        observation_spaces = {
            "odometry": spaces.Box(-odometry_limits, odometry_limits, dtype=np.float64),
            "range": spaces.Box(0.0, self._camera.range_limit, (capacity,), np.float64),
            "bearing": spaces.Box(-math.pi, math.pi, (capacity,), np.float64),
            "signature": spaces.Box(-1, int(self.geometry.pole_ids.max()), (capacity,), np.int64),
            "valid": spaces.MultiBinary(capacity),
            "head_pan": spaces.Box(-pan_limit, pan_limit, (1,), np.float64),
        }
        if self._has_extra_variance:
            observation_spaces[estimators.ODOMETRY_EXTRA_VARIANCE] = spaces.Box(
                np.zeros(3), extra_variance_limit, dtype=np.float64
            )
        self.observation_space = spaces.Dict(observation_spaces)
        self._noise: NoiseSource | None = None
        self._step_index = 0
        self._substep_index = 0
        self._previous_command = (0.0, 0.0, 0.0)
        self._last_detections: Detections | None = None
        self._pan = 0.0
        self._background: render.FieldPicture | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        if options:
            raise EnvArgumentError(
                f"options: AiboFieldEnv.reset takes no options, got {sorted(options)}; "
                "configure the episode through the scenario or its overrides"
            )
        self._noise = NoiseSource(self.np_random)
        self._world.reset()
        self._markers.reset()
        self._step_index = 0
        self._substep_index = 0
        self._previous_command = (0.0, 0.0, 0.0)
        self._head.reset()
        self._camera.start_episode(self._noise)
        self._odometer.start_episode(self._noise)
        self._camera.begin_step()
        x, y, theta = self._world.pose()
        self._pan = self._head.pan(0.0)
        self._camera.capture(x, y, theta, self._pan, 0.0, self._noise)
        return self._emit(np.zeros(3), x, y, theta)

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self._noise is None:
            raise EnvArgumentError("step: call reset() before the first step")
        command = self._odometer.executed_command(self._gait_command(action))
        forward, sideways, turn = command
        world, camera, head, noise = self._world, self._camera, self._head, self._noise
        world.command(forward, sideways, turn)
        camera.begin_step()
        substep, per_frame = self._substep, self._substeps_per_frame
        compensate = self._compensate
        index = self._substep_index
        pose = pan = None
        # Substeps after this one to the end of the step: the gait walks the command through
        # them (the first substep walked the previous one, the lag), so a frame's motion to
        # the step end is the command held for that long.
        for remaining in range(self._substeps - 1, -1, -1):
            world.advance(substep)
            index += 1
            if index % per_frame == 0:
                pose = world.pose()
                motion = None
                if compensate and remaining:
                    motion = twist_motion(forward, sideways, turn, remaining * substep)
                frame_time = index * substep
                pan = head.pan(frame_time)
                camera.capture(*pose, pan, frame_time, noise, motion)
            else:
                pose = None
        self._substep_index = index
        self._step_index += 1
        # A frame at the step end has the pose and pan of the step end.
        self._pan = pan if pose is not None else head.pan(index * substep)
        odometry = self._odometer.measure(self._previous_command, command, noise)
        self._previous_command = command
        observation, info = self._emit(odometry, *(pose or world.pose()))
        return observation, 0.0, False, False, info

    def point_head(self, target: float) -> None:
        """Commanded head only (``head.mode = "commanded"``): slew the head toward pan
        ``target`` [rad] from now on, at ``head.pan_speed``; it holds the target once there.
        ``target`` must be finite and within the software limit +-89.6 deg (values beyond it
        by no more than float32 rounding are clipped); anything else raises
        ``slam_env.InvalidActionError``."""
        head = self._head
        if not isinstance(head, CommandedHead):
            raise EnvArgumentError(
                "point_head: the scenario's head sweeps (head.mode = 'sweep'); set "
                "head.mode = 'commanded' to point it"
            )
        if self._noise is None:
            raise EnvArgumentError("point_head: call reset() before pointing the head")
        try:
            value = float(target)
        except (TypeError, ValueError):
            value = math.nan
        limit = head.limit
        if not -limit * (1.0 + _ACTION_SLACK) <= value <= limit * (1.0 + _ACTION_SLACK):
            raise InvalidActionError(
                f"point_head: expected a finite pan target within +-{limit:.6g} rad "
                f"(+-{PAN_LIMIT_DEG} deg), got {target!r}"
            )
        head.point(min(max(value, -limit), limit), self._substep_index * self._substep)

    def _gait_command(self, action: Any) -> tuple[float, float, float]:
        """The action as (forward, sideways, turn) floats (a differential base's (forward,
        turn) with no sideways), clipped to the gait limits when it exceeds them by no more
        than float32 rounding; anything else invalid raises."""
        shape = self.action_space.shape
        if type(action) is np.ndarray and action.shape == shape and action.dtype.kind in "fiu":
            values = action.tolist()
        else:
            try:
                array = np.asarray(action)
            except (TypeError, ValueError):
                array = None
            # real numbers only: a complex action would lose its imaginary part silently, an
            # object or text one fail in the comparisons below
            if array is None or array.shape != shape or array.dtype.kind not in "biuf":
                parts = "forward m/s, turn rad/s" if self._unicycle else _LEGGED_ACTION
                raise InvalidActionError(
                    f"action: expected an array of {shape[0]} real numbers ({parts}), "
                    f"got {action!r}"
                )
            values = array.astype(np.float64).tolist()
        if self._unicycle:
            forward, turn = values
            sideways = 0.0
        else:
            forward, sideways, turn = values
        limit_forward, limit_sideways, limit_turn = self._limits
        if (
            -limit_forward <= forward <= limit_forward
            and -limit_sideways <= sideways <= limit_sideways
            and -limit_turn <= turn <= limit_turn
        ):
            return forward, sideways, turn
        slack_forward, slack_sideways, slack_turn = self._slack_limits
        if not (
            -slack_forward <= forward <= slack_forward
            and -slack_sideways <= sideways <= slack_sideways
            and -slack_turn <= turn <= slack_turn
        ):
            raise InvalidActionError(
                f"action: expected finite values within the gait limits forward "
                f"[-{limit_forward:g}, {limit_forward:g}] m/s, sideways "
                f"[-{limit_sideways:g}, {limit_sideways:g}] m/s, turn "
                f"[-{limit_turn:g}, {limit_turn:g}] rad/s, got {values}"
            )
        return (
            min(max(forward, -limit_forward), limit_forward),
            min(max(sideways, -limit_sideways), limit_sideways),
            min(max(turn, -limit_turn), limit_turn),
        )

    def _emit(
        self, odometry: np.ndarray, x: float, y: float, theta: float
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        detections = self._camera.slots()
        self._last_detections = detections
        observation = {
            "odometry": odometry,
            "range": detections.range,
            "bearing": detections.bearing,
            "signature": detections.signature,
            "valid": detections.valid,
            "head_pan": np.array((self._pan,)),
        }
        if self._has_extra_variance:
            observation[estimators.ODOMETRY_EXTRA_VARIANCE] = self._odometer.extra_variance()
        info = {
            "pose": np.array((x, y, wrap_angle(theta))),
            "time": self._step_index * self._dt,
            "marker": self._markers.update(x, y),
            "true_signature": detections.true_signature,
            "detection_pose": detections.pose,
            "detection_pan": detections.pan,
            "detection_time": detections.time,
            "dropped_detections": self._camera.dropped,
        }
        if self._has_extra_info:
            info.update(self._camera.extra_info())
            info.update(self._odometer.extra_info())
        return observation, info

    def close(self) -> None:
        """Release the physics world's space now rather than when the garbage collector gets
        to it (``slam_env.physics.World``); ``reset`` builds a new one."""
        self._world.close()
        self._noise = None
        self._last_detections = None
        super().close()

    def render(self) -> np.ndarray | None:
        """The current state drawn from above: (H, W, 3) uint8 (see ``slam_env.render``)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self._world.closed:
            raise EnvArgumentError("render: the environment is closed; call reset() first")
        if self._background is None:
            self._background = render.field_picture(self.geometry)
        x, y, theta = self._world.pose()
        rays, classes = self._rays((x, y, theta))
        return render.draw_state(
            self._background,
            self.geometry,
            robot_corners=self._world.robot_corners(),
            pose=(x, y, theta),
            camera_axis=theta + self._pan,
            fov=self.scenario.sensor.fov,
            max_range=self.scenario.sensor.max_range,
            rays=rays,
            ray_classes=classes,
            occluders=self._world.occluder_outlines(),
            heading_length=render.HEADING_LENGTH * self.scenario.robot.length,
        )

    def _rays(
        self, end_pose: tuple[float, float, float]
    ) -> tuple[list[tuple[tuple[float, float], tuple[float, float]]], np.ndarray]:
        """The last step's detections as rays from the camera at its frame to where the
        measured range and bearing put the pole, seen from the pose they are relative to (the
        step's end pose when motion-compensated, else the frame's pose), and their classes
        (codes of ``slam_env.rays.ray_codes``)."""
        detections = self._last_detections
        if detections is None:
            return [], np.empty(0, dtype=np.int64)
        slots = np.flatnonzero(detections.valid)
        rays = []
        for index in slots.tolist():
            frame_x, frame_y, frame_theta = detections.pose[index].tolist()
            x, y, theta = end_pose if self._compensate else (frame_x, frame_y, frame_theta)
            direction = theta + detections.bearing[index]
            reach = detections.range[index]
            tip = (x + reach * math.cos(direction), y + reach * math.sin(direction))
            rays.append(((frame_x, frame_y), tip))
        return rays, ray_codes(detections.signature[slots], detections.true_signature[slots])


def make_env(
    scenario: str | Path | Scenario = "gutmann",
    overrides: Mapping[str, Any] | None = None,
    render_mode: str | None = None,
) -> gym.Env:
    """The entry point of ``slam_env/AiboField-v0``: an :class:`AiboFieldEnv` inside a
    ``TimeLimit`` of its scenario's ``max_episode_steps``.

    The id is registered without ``max_episode_steps`` because ``gymnasium.make`` would wrap
    that one value around every scenario; the entry point applies each scenario's own limit
    instead (Gymnasium 1.x lets entry points add wrappers), and ``env.spec.max_episode_steps``
    reports it."""
    env = AiboFieldEnv(scenario, overrides=overrides, render_mode=render_mode)
    return TimeLimit(env, env.scenario.max_episode_steps)


make_env.metadata = AiboFieldEnv.metadata
