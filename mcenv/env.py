"""``MotionCodeKitchen-v0``: a gymnasium env in which a floating hand performs kitchen motions.

A thin env in the style of gymnasium's ``mujoco_env``: :class:`mcenv.physics.KitchenSim` owns the
model and its physics; this class adds the spaces, reset/step/render and the trajectory record.

Action: Box [-1, 1]^7, clipped: hand linear velocity (3, world frame; 1 = 0.3 m/s,
``physics.LINEAR_SPEED``), angular velocity (3, world frame; 1 = 2.5 rad/s,
``physics.ANGULAR_SPEED``), grip (1; > 0 closes the fingers and, on the step it turns positive,
grasps the nearest graspable object within 5 cm of the hand's grasp point, ``GRASP_REACH``: a
weld for free tools and items, a point connect for the door and drawer handles; <= 0 opens and
releases). The velocities move the hand's mocap target, which the hand follows through a weld,
so a blocked hand stops (the target runs at most 3 cm ahead). A NaN action raises ValueError.

Episode: reset() puts the hand at the task's start pose next to the passive object, with the
task's tool already held; the episode truncates after ``max_steps`` control steps, and the last
step's info holds ``executed_code``, ``code_hamming`` and ``evidence`` from
``mcenv.labeller.measure_code`` and the reward ``code_reward(target, executed)`` (0 before).

Model and data: ``env.unwrapped.model`` and ``.data`` are those of the kitchen the current
episode runs on, and reset() may switch them: the dough is simulated only in episodes whose
passive object is the dough; every other episode runs on a kitchen where it is drawn in its
settled shape but has no DOFs and no contacts (``mcenv.physics.dough_reachable``). Read them
after each reset; never keep one across a reset.

Observation: Dict with ``"state"`` (see :attr:`MotionCodeKitchenEnv.state_layout`),
``"target_code"`` (MultiBinary(9)) and, with ``obs_mode="rgb"``, ``"image"`` (uint8 HxWx3).

Version history: v0, the first version.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from mcenv import gl

gl.check_variable()  # before mujoco's import, which fails on an invalid MUJOCO_GL

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium import spaces  # noqa: E402

from mcenv import scene  # noqa: E402
from mcenv.physics import KitchenSim  # noqa: E402
from mcenv.state import STATE_FIELDS, state_layout  # noqa: E402
from mcenv.tasks import (  # noqa: E402
    TASKS,
    NoTaskForCode,
    Start,
    Task,
    get_task,
    task_variants,
    tasks_for_code,
)
from mcenv.taxonomy import MotionCode  # noqa: E402
from mcenv.trajectory import Trajectory, TrajectoryRecorder  # noqa: E402

OBS_MODES: tuple[str, ...] = ("state", "rgb")
QUALITIES: tuple[str, ...] = ("fast", "high")

QUALITY_PRESETS: dict[str, dict[str, int | bool]] = {
    "fast": {"offsamples": 0, "shadowsize": 0, "shadows": False},
    "high": {"offsamples": 4, "shadowsize": 2048, "shadows": True},
}
"""Render presets. ``fast`` (default): no shadows and no MSAA, the two costs measured.md found
dominate software GL (about 10x). ``high``: 4x MSAA and a 2048 shadow map from the key light."""

CULLED_GROUP = 5
"""The geom group a geom outside the view is moved to while the scene is updated: one that the
env's scene option does not draw (MuJoCo draws groups 0-2 by default)."""


def _drawn_option() -> mujoco.MjvOption:
    """What the env draws: MuJoCo's defaults without sites. Sites (tool tips, handle grips, the
    grasp point) are the physics' markers, not part of the look: the default draws them as grey
    3-5 mm balls (1-2 pixels of a 112 px frame, a cue no real video has, 13-17% of a frame's
    CPU)."""
    option = mujoco.MjvOption()
    option.sitegroup[:] = 0
    return option


STATE_BOUND = 50.0
"""Bound of every state value: positions (m) lie within a few metres, quaternions within 1,
velocities far below this; values are clipped to it so observations stay in the space."""


def _check_positive(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ValueError(f"{name} must be a positive int, got {value!r}")
    return int(value)


def _check_choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(choices)}; got {value!r}")
    return str(value)


class MotionCodeKitchenEnv(gym.Env):
    """The kitchen env; every kwarg is typed and JSON-serialisable (so ``EnvSpec.to_json`` works).

    Args:
        render_mode: ``"rgb_array"`` (uint8 HxWx3), ``"depth_array"`` (float32 metres) or None.
        width, height: image size in pixels, for render() and the ``"image"`` observation.
        camera: a view (``scene.parse_view``): ``"ego"`` (head-mounted, drawn per episode from
            ``scene.VIEW_RANGES["train"]``), ``"ego-heldout"`` (from the held-out range),
            ``"third"`` (across the counter), ``"top"``, or a pose between two of them
            (``"ego-third-50"``).
        obs_mode: ``"state"``, or ``"rgb"`` to add the camera image to the observation.
        quality: ``"fast"`` or ``"high"`` (see ``QUALITY_PRESETS``).
        max_steps: control steps per episode; the episode truncates after them.
        frame_skip: physics steps (2 ms each) per control step.
        task: the task used when reset() gets no option (None: drawn from the seed).
    """

    metadata = {"render_modes": ["rgb_array", "depth_array"], "render_fps": 25}

    def __init__(
        self,
        render_mode: str | None = None,
        width: int = 112,
        height: int = 112,
        camera: str = "ego",
        obs_mode: str = "state",
        quality: str = "fast",
        max_steps: int = 150,
        frame_skip: int = 20,
        task: str | None = None,
    ) -> None:
        if render_mode is not None:
            _check_choice("render_mode", render_mode, tuple(self.metadata["render_modes"]))
        self.render_mode = render_mode
        self.width = _check_positive("width", width)
        self.height = _check_positive("height", height)
        self.camera = scene.parse_view(camera).name
        self.obs_mode = _check_choice("obs_mode", obs_mode, OBS_MODES)
        self.quality = _check_choice("quality", quality, QUALITIES)
        self.max_steps = _check_positive("max_steps", max_steps)
        self.frame_skip = _check_positive("frame_skip", frame_skip)
        self.default_task = get_task(task).name if task is not None else None

        self.sim = KitchenSim()
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self._renderers: dict[int, mujoco.Renderer] = {}
        self._scene_option = _drawn_option()
        self._ego_views: dict[str, scene.EgoView] = {}
        self._gaze = np.zeros(3)

        self.state_layout: dict[str, slice] = state_layout()
        start = self._state_size = sum(size for _, size in STATE_FIELDS)
        obs: dict[str, spaces.Space] = {
            "state": spaces.Box(-STATE_BOUND, STATE_BOUND, (start,), np.float64),
            "target_code": spaces.MultiBinary(MotionCode.LENGTH),
        }
        if self.obs_mode == "rgb":
            obs["image"] = spaces.Box(0, 255, (self.height, self.width, 3), np.uint8)
        self.observation_space = spaces.Dict(obs)
        self.action_space = spaces.Box(-1.0, 1.0, (7,), np.float32)

        self.task: Task | None = None
        self._steps = 0
        self._recorder: TrajectoryRecorder | None = None
        self._labeller: Any = None

    @property
    def model(self) -> mujoco.MjModel:
        """The model the current episode runs on (reset may switch it; see the module doc)."""
        return self.sim.model

    @property
    def data(self) -> mujoco.MjData:
        """The data the current episode runs on (reset may switch it; see the module doc)."""
        return self.sim.data

    @property
    def dt(self) -> float:
        """Seconds per control step."""
        return float(self.model.opt.timestep) * self.frame_skip

    # ----- episode -----------------------------------------------------------------------

    def _choose_task(self, options: dict[str, Any] | None) -> tuple[Task, MotionCode]:
        """(task, target code) from the options, else the env's default, else drawn from the
        seed; then the task's variant (its objects) from the options, else drawn from the seed.

        A ``target_code`` alone draws a task declaring it; with ``task`` too, the caller has set
        the scene (e.g. ``mcenv.wrappers.TargetCodeWrapper`` or ``mcenv.demos.record_composed``
        for a code that only a synthesized motion performs) and the code is only the target."""
        options = dict(options or {})
        unknown = set(options) - {"task", "variant", "target_code", "appearance", "start"}
        if unknown:
            raise ValueError(
                f"reset options: unknown keys {sorted(unknown)}; "
                "use task, variant, target_code, appearance, start"
            )
        target = MotionCode.parse(options["target_code"]) if "target_code" in options else None
        if "task" in options:
            name = get_task(options["task"]).name
        elif target is not None:
            try:
                found = tasks_for_code(target)
            except NoTaskForCode as err:
                raise NoTaskForCode(
                    f"{err}. For a code no task declares, the caller sets the scene: "
                    "mcenv.wrappers.TargetCodeWrapper(env, code) does, or reset with "
                    "options={'target_code': code, 'task': ..., 'variant': ...} from "
                    "mcenv.compose.context_for(code, seed)"
                ) from None
            name = found[int(self.np_random.integers(len(found)))].name
        elif self.default_task is not None:
            name = self.default_task
        else:
            name = TASKS[int(self.np_random.integers(len(TASKS)))]
        if "variant" in options:
            task = get_task(name, options["variant"])
        else:
            variants = task_variants(name)
            pick = int(self.np_random.integers(len(variants))) if len(variants) > 1 else 0
            task = variants[pick]
        if "start" in options:
            start = options["start"]
            if not isinstance(start, Start):
                raise ValueError(f"reset options: start must be a mcenv.tasks.Start, got {start!r}")
            task = replace(task, start=start)
        return task, task.code if target is None else target

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode: the task's start pose, the tool already held when it uses one.

        ``options`` may hold ``task`` (a name); ``target_code`` (alone: a task declaring that
        code is drawn; with ``task``: that task's scene, rewarded against the code); ``start``
        (a ``mcenv.tasks.Start`` replacing the task's start pose, as a synthesized motion sets
        one); ``variant`` (which of the task's compatible object sets,
        ``mcenv.tasks.task_variants``; drawn from the seed when absent); and ``appearance``:
        ``"train"`` (default) or ``"heldout"``, colours, lighting and camera poses from ranges
        disjoint from train's (``scene.APPEARANCES``).
        """
        super().reset(seed=seed)
        task, self.target = self._choose_task(options)
        appearance = (options or {}).get("appearance", "train")
        _check_choice("appearance", appearance, scene.APPEARANCES)
        self.task = task
        self.sim.reset(task, self.np_random, appearance)
        self._draw_views()
        self._steps = 0
        self._recorder = TrajectoryRecorder(self.dt, task.active, task.passive)
        self._recorder.append(**self.sim.sample())
        return self._observation(), self._info()

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Apply one action for ``frame_skip`` physics steps and record the sample."""
        if self.task is None or self._recorder is None:
            raise RuntimeError("call reset() before step()")
        act = np.asarray(action, dtype=np.float64)
        if act.shape != (7,):
            raise ValueError(f"action must have shape (7,), got {act.shape}")
        if np.isnan(act).any():
            raise ValueError(f"action contains NaN: {act.tolist()}")
        act = np.clip(act, -1.0, 1.0)
        self.sim.control(act, self.dt)
        self.sim.step(self.frame_skip)
        self._steps += 1
        self._recorder.append(**self.sim.sample())
        truncated = self._steps >= self.max_steps
        info = self._info()
        reward = 0.0
        if truncated:
            reward = self._score(info)
        return self._observation(), reward, False, truncated, info

    def _score(self, info: dict[str, Any]) -> float:
        """At the episode's end, measure the executed code and give the labeller's reward."""
        labeller = self._load_labeller()
        if self.task is None:
            return 0.0
        executed, evidence = labeller.measure_code(self.trajectory())
        info["executed_code"] = str(executed)
        info["code_hamming"] = int(self.target.hamming(executed))
        info["evidence"] = evidence
        return float(labeller.code_reward(self.target, executed))

    def _load_labeller(self) -> Any:
        """mcenv.labeller, imported at the first episode's end rather than with the env (it
        brings scipy in)."""
        if self._labeller is None:
            import mcenv.labeller as labeller

            self._labeller = labeller
        return self._labeller

    def trajectory(self) -> Trajectory:
        """The episode so far, one sample per control step (and one at reset)."""
        if self._recorder is None or self.task is None:
            raise RuntimeError("call reset() before trajectory()")
        task = self.task
        meta = {"task": task.name, "variant": str(task.variant), "objects": task.objects}
        return self._recorder.finish(meta=meta)

    # ----- observation -------------------------------------------------------------------

    def _state(self) -> np.ndarray:
        sim, d = self.sim, self.data
        state = np.zeros(self._state_size)
        lay = self.state_layout
        state[lay["hand_pos"]] = d.xpos[sim.hand]
        state[lay["hand_quat"]] = d.xquat[sim.hand]
        vel = sim.hand_velocity()
        state[lay["hand_angvel"]] = vel[:3]
        state[lay["hand_linvel"]] = vel[3:]
        state[lay["grip"]] = sim.grip
        state[lay["fingers"]] = sim.finger_opening()
        state[lay["holding"]] = float(sim.held_body >= 0 or sim.held_handle >= 0)
        state[lay["tip_pos"]] = d.site_xpos[sim.tip_site]
        state[lay["tool_pos"]] = d.xpos[sim.tool_body]
        state[lay["tool_quat"]] = d.xquat[sim.tool_body]
        pos, quat = sim.passive_pose()
        state[lay["passive_pos"]] = pos
        state[lay["passive_quat"]] = quat
        if sim.passive_joint >= 0:
            state[lay["passive_joint"]] = d.qpos[sim.passive_joint]
        state[lay["pieces"]] = sim.pieces()
        return np.clip(state, -STATE_BOUND, STATE_BOUND)

    def _observation(self) -> dict[str, np.ndarray]:
        assert self.task is not None
        obs = {
            "state": self._state(),
            "target_code": np.array(self.target.bits, dtype=np.int8),
        }
        if self.obs_mode == "rgb":
            obs["image"] = self._render_rgb()
        return obs

    def _info(self) -> dict[str, Any]:
        assert self.task is not None
        return {
            "task": self.task.name,
            "variant": self.task.variant,
            "nouns": self.task.nouns,
            "target_code": str(self.target),
            "active": self.task.active,
            "passive": self.task.passive,
            "grip_closed": bool(self.task.start.closed or self.task.start.held is not None),
        }

    # ----- rendering ---------------------------------------------------------------------

    def _draw_views(self) -> None:
        """Draw the episode's ego views (train and held-out range) from a child of the
        episode's RNG, so the physics' draws stay as they were; gaze at the hand and the
        passive object, as ``scene.aim_ego`` aims the model's own ego camera."""
        rng = self.np_random.spawn(1)[0]
        self._ego_views = {v: scene.draw_ego_view(rng, v) for v in scene.VIEW_RANGES}
        self._gaze = (self.data.xpos[self.sim.hand] + self.sim.passive_pose()[0]) / 2
        self._start_time = float(self.data.time)

    @property
    def ego_views(self) -> dict[str, scene.EgoView]:
        """This episode's ego views by range name (``train`` for ``ego``, ``heldout`` for
        ``ego-heldout``)."""
        return dict(self._ego_views)

    def view_pose(self, view: str, at: float | None = None) -> scene.CameraPose:
        """Where view ``view`` is at the current step, or ``at`` seconds into the episode: an
        ego view moves with the head (the scene's cameras stand still)."""
        spec = scene.parse_view(view)
        first = self._base_pose(spec.first, at)
        if spec.second is None:
            return first
        return scene.blend_poses(first, self._base_pose(spec.second, at), spec.fraction)

    def _base_pose(self, name: str, at: float | None = None) -> scene.CameraPose:
        if name in ("ego", scene.HELDOUT_EGO):
            ego = self._ego_views["train" if name == "ego" else "heldout"]
            # Physics time, not control steps: a frame rendered between substeps (a video at a
            # higher rate than the control step) sees the head where it is at that instant.
            t = float(self.data.time) - self._start_time if at is None else float(at)
            return ego.pose(self._gaze, t)
        cam = self.model.camera(name).id
        xmat = self.data.cam_xmat[cam].reshape(3, 3).copy()
        fovy = float(self.model.cam_fovy[cam])
        return scene.CameraPose(self.data.cam_xpos[cam].copy(), xmat, fovy)

    def update_scene_for(self, view: str) -> mujoco.Renderer:
        """The renderer with its scene updated for ``view`` (then ``render()`` it, or enable
        depth or segmentation first): a scene camera as MuJoCo places it, any other view by
        writing its pose into the scene's GL cameras and its headlight (which MuJoCo puts at
        the camera), leaving the model and the data untouched."""
        if self.task is None:
            raise RuntimeError("call reset() before rendering")
        renderer = self._get_renderer()
        spec = scene.parse_view(view)
        pose = self.view_pose(view)
        own_camera = spec.second is None and spec.first in scene.CAMERA_NAMES
        camera = spec.first if own_camera and spec.first != "ego" else "ego"
        self._update_visible(renderer, self.model.camera(camera).id, pose)
        if camera != "ego":
            return renderer
        for gl_cam in renderer.scene.camera:
            half = gl_cam.frustum_near * np.tan(np.radians(pose.fovy) / 2)
            gl_cam.pos[:] = pose.pos
            gl_cam.forward[:] = pose.forward
            gl_cam.up[:] = pose.up
            gl_cam.frustum_bottom, gl_cam.frustum_top = -half, half
        for i in range(renderer.scene.nlight):
            light = renderer.scene.lights[i]
            if light.headlight:
                light.pos[:] = pose.pos
                light.dir[:] = pose.forward
        return renderer

    def _update_visible(
        self, renderer: mujoco.Renderer, camera: int, pose: scene.CameraPose
    ) -> None:
        """Update the renderer's scene with the geoms ``pose`` can see: the others (wholly out
        of its frustum, ``CameraPose.sees``) are left out for this update only, which changes
        no pixel and spares llvmpipe their vertices (a fifth of an ego frame's CPU). Nothing is
        left out where an unseen geom could still show: its shadow (the ``high`` preset) or its
        reflection (a reflective material)."""
        m = self.model
        unseen_shows = QUALITY_PRESETS[self.quality]["shadows"] or (m.mat_reflectance > 0).any()
        hidden = np.zeros(m.ngeom, bool)
        if not unseen_shows:
            hidden = ~pose.sees(self.data.geom_xpos, m.geom_rbound, self.width / self.height)
            hidden &= m.geom_rbound > 0  # a plane's bound is 0: it reaches every view
        groups = m.geom_group[hidden].copy()
        m.geom_group[hidden] = CULLED_GROUP
        try:
            renderer.update_scene(self.data, camera=camera, scene_option=self._scene_option)
        finally:
            m.geom_group[hidden] = groups

    def _get_renderer(self) -> mujoco.Renderer:
        """The current model's renderer (one per model: a GL context holds its model's
        assets), created on first use with the quality preset applied to the model."""
        m = self.model
        renderer = self._renderers.get(id(m))
        if renderer is None:
            preset = QUALITY_PRESETS[self.quality]
            m.vis.global_.offwidth = max(m.vis.global_.offwidth, self.width)
            m.vis.global_.offheight = max(m.vis.global_.offheight, self.height)
            m.vis.quality.offsamples = int(preset["offsamples"])
            m.vis.quality.shadowsize = int(preset["shadowsize"])
            m.light_castshadow[:] = False
            if preset["shadows"]:
                m.light_castshadow[m.light("key").id] = True
            renderer = gl.guarded(lambda: mujoco.Renderer(m, self.height, self.width))
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(preset["shadows"])
            self._renderers[id(m)] = renderer
        return renderer

    def _render_rgb(self) -> np.ndarray:
        return self.update_scene_for(self.camera).render()

    def render_camera(self, camera: str) -> np.ndarray:
        """uint8 HxWx3 from any view (``scene.parse_view``: ``ego``, ``third``, ``top``,
        ``ego-heldout``, ``ego-third-50``...) of the current state, so one episode can be
        recorded from several views."""
        if self.task is None:
            raise RuntimeError("call reset() before render_camera()")
        return self.update_scene_for(camera).render().copy()

    def render(self) -> np.ndarray | None:
        """The camera image: uint8 HxWx3 for ``rgb_array``, float32 metres for ``depth_array``."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to make()")
            return None
        if self.task is None:
            raise RuntimeError("call reset() before render()")
        if self.render_mode == "rgb_array":
            return self._render_rgb()
        renderer = self._get_renderer()
        renderer.enable_depth_rendering()
        try:
            renderer = self.update_scene_for(self.camera)
            depth = renderer.render().astype(np.float32)
        finally:
            renderer.disable_depth_rendering()
        return depth

    def close(self) -> None:
        """Free the renderers' GL contexts."""
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers = {}


__all__ = ["MotionCodeKitchenEnv", "NoTaskForCode"]
