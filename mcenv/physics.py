"""The kitchen's physics: hand drive, grasping, cutting, task start poses, and sensing.

:class:`KitchenSim` owns one compiled kitchen (``mcenv.scene``) and does what the gym env needs
each step: move the mocap target, grasp or release by switching a weld (or a point connect for
handles) with the current relative pose written into ``eq_data``, release the loaf's welds once
the blade has passed through a cut plane, and measure the trajectory sample from physics
(contacts, penetration, deformation, pieces). It never reads a task's declared code.

The kitchen is compiled twice: with the dough simulated, for the episodes whose passive object
is the dough, and with the dough static (a mesh of its settled skin: drawn alike, no DOFs, no
contacts) for every other episode, which cannot touch it. :meth:`KitchenSim.reset` picks one,
so ``model`` and ``data`` may be other objects after each reset.
"""

from __future__ import annotations

import functools
from typing import Protocol

import mujoco
import numpy as np

from mcenv import scene


class StartPose(Protocol):
    """How an episode starts, as plain data (``mcenv.tasks.Start`` is one): the fields the
    physics reads to place the hand, the held body and the passive object."""

    tip: tuple[float, float, float]
    frame: str
    euler: tuple[float, float, float]
    held: str | None
    closed: bool
    joints: tuple[tuple[str, float], ...]
    cut_plane: int | None
    place: str | None


class Setup(Protocol):
    """What one episode manipulates, as plain data (a ``mcenv.tasks.Task`` is one): the held
    tool (None for the bare hand), the passive object's body name and the start pose. The
    physics never reads a task's name or declared code."""

    @property
    def tool(self) -> str | None: ...

    @property
    def passive(self) -> str: ...

    @property
    def start(self) -> StartPose: ...


LINEAR_SPEED = 0.3
"""Hand speed (m/s) at action magnitude 1: a 10 cm stroke in a third of a second."""

ANGULAR_SPEED = 2.5
"""Hand angular speed (rad/s) at action magnitude 1: a quarter turn in 0.6 s (a pour)."""

MAX_LEAD = 0.03
"""How far (m) the mocap target may run ahead of the hand; a blocked hand (a closed door, the
board under a knife) does not wind up a spring that later fires it off."""

WORKSPACE_LOW = np.array([-0.25, -0.8, 0.88])
WORKSPACE_HIGH = np.array([0.8, 0.8, 1.5])
"""Box (m) the mocap target is kept in: above the counter, in front of the wall."""

GRASP_REACH = 0.05
"""A grip grasps the nearest graspable object whose grasp point is within this (m) of the
hand's grasp point: about the fingers' half opening."""

FINGER_CLOSED = 0.043
"""Finger slide target (m) when gripping: fully closed; the fingers stop on what they hold."""

SETTLE_STEPS = 60
"""Physics steps (0.12 s) run at reset with the hand held still, so resting objects, the held
tool and the fingers start at rest."""

CUT_PLANE_TOLERANCE = 0.01
"""The blade edge must be within this (m) of a cut plane to release it (a slice is 1.4-5 cm)."""

CUT_DEPTH_MARGIN = 0.006
"""... and its edge within this (m) of the loaf's bottom: the blade has passed through."""

BLADE_HALF_LENGTH = 0.085
"""Half the knife blade's length (m), from assets/knife.xml."""

START_JITTER = 0.004
"""Per-seed jitter (m, uniform +-) of the hand's start position."""

TOOL_SEATS: dict[str, tuple[float, float, float]] = {"turner": (0.125, 0.0, -0.010)}
"""Where an object rests on a held tool (m, tool frame): the top of the turner's blade, from
assets/turner.xml; used by tasks that start with the passive object on the tool."""

DOUGH_SETTLE_STEPS = 4000
"""Physics steps (8 s) that settle the dough under gravity in a model of it alone: its node
speeds fall below 1e-7 m/s by 3,700 (measured). Every episode starts from that shape, so
deformation is measured from a shape at rest, not from one still sagging and ringing (from
the unsettled grid, an untouched dough read 0.03-0.05, near SOFT_DEFORMATION)."""


@functools.cache
def settled_dough() -> dict[str, np.ndarray]:
    """The dough's free node positions once settled: joint qpos per node body name."""
    m = mujoco.MjModel.from_xml_string(scene.dough_xml())
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, nstep=DOUGH_SETTLE_STEPS)
    out = {}
    for b in range(1, m.nbody):
        adr, num = m.body_jntadr[b], m.body_jntnum[b]
        out[m.body(b).name] = d.qpos[m.jnt_qposadr[adr] : m.jnt_qposadr[adr] + num].copy()
    return out


def dough_skin(model: mujoco.MjModel, data: mujoco.MjData) -> scene.DoughSkin:
    """The dough flex's skin as MuJoCo draws it in this state (``mjv_updateScene`` with the
    default options, as ``mujoco.Renderer`` renders): its triangles, offset by the flex's radius,
    and their normals. No GL is needed."""
    scn = mujoco.MjvScene(model, maxgeom=model.ngeom + 100)
    mujoco.mjv_updateScene(
        model,
        data,
        mujoco.MjvOption(),
        mujoco.MjvPerturb(),
        mujoco.MjvCamera(),
        int(mujoco.mjtCatBit.mjCAT_ALL),
        scn,
    )
    f = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_FLEX, "dough")
    adr, used = int(scn.flexfaceadr[f]), int(scn.flexfaceused[f])
    faces = np.array(scn.flexface[9 * adr : 9 * (adr + used)], float).reshape(used, 3, 3)
    normals = np.array(scn.flexnormal[9 * adr : 9 * (adr + used)], float).reshape(used, 3, 3)
    return faces, normals


def dough_reachable(task: Setup) -> bool:
    """Whether an episode can touch the dough, from its plain data: its passive object is the
    dough. Every other episode runs on the kitchen whose dough is static: no scripted or
    composed episode touches the dough unless it is the passive object (measured: the 111
    episodes of ``check-labels --seeds 3`` and the 130 of ``compose --check --seeds 1`` on
    the simulated dough, 0 physics steps with a flex contact outside the 9 dough episodes)."""
    return task.passive == "dough"


SLEEP = True
"""Let resting trees sleep (MuJoCo's island sleeping): a tree whose speed stays under the
model's ``sleep_tolerance`` (1 mm/s) for ``mjMINAWAKE`` steps drops out of kinematics, collision
and the solver until a contact with an awake body or a constraint wakes it. The hand, the held
tool, the active tool and the passive object never sleep (the cut releases a loaf weld with
no contact, and the labeller reads their poses), so only objects that take no part in the
episode sleep; measured here, a scripted episode's physics costs 2.1-2.6x less CPU (13
tasks, mujoco 4.0.1 and 4.1.0), and only the awake trees' contacts are computed."""

SLEEP_TOLERANCE = 1e-3
"""Speed (m/s, MuJoCo's ``sleep_tolerance``) under which a tree may fall asleep: 1 mm/s, the
default of mujoco 4.0.1 and 4.1.0, set here so another version's default cannot change which
trees sleep."""

MATERIALS: dict[str, tuple[str, str]] = {
    "loaf": ("cuttable", "bread: a blade passes into it (the knife's collision bits skip it)"),
    "patty": ("cuttable", "minced meat: a blade pierces it (no knife collision)"),
    "bowl_contents": ("fluid", "batter or soup: a spoon or whisk enters it (no collision)"),
    "towel": ("cloth", "cloth: a compliant contact (solref 0.06) lets the hand sink in"),
    "dough": ("flex", "dough: a MuJoCo flex whose shape changes under a press"),
}
"""The one table of declared material properties: object (body, body-name prefix such as the
loaf's slices ``loaf_0``, or geom) -> (kind, why). Sensing reads it, never the running task:
depth inside a ``cuttable`` or ``fluid`` object that the model lets the active unit pass into
is penetration (MuJoCo cannot simulate admittance, so non-colliding geoms stand in for it);
``cloth`` and ``flex`` need no entry to be sensed (their contact depth and vertex motion come
from physics) and are listed so the table says what each soft object is. Every other object
is rigid."""

ADMITTING_KINDS: tuple[str, ...] = ("cuttable", "fluid")
"""Material kinds whose overlap with the active unit is measured as penetration."""


def material_of(name: str) -> str:
    """The declared material kind of a body or geom name ("rigid" when not in MATERIALS)."""
    if name in MATERIALS:
        return MATERIALS[name][0]
    base = name.rsplit("_", 1)[0]
    return MATERIALS[base][0] if base in MATERIALS else "rigid"


def _geoms_of(model: mujoco.MjModel, body: int) -> range:
    """Geom ids that belong to one body (they are contiguous)."""
    start = int(model.body_geomadr[body])
    return range(start, start + int(model.body_geomnum[body])) if start >= 0 else range(0)


def _euler_quat(euler_deg: tuple[float, float, float]) -> np.ndarray:
    """Quaternion of z (yaw), then y (pitch), then x (roll) rotations, in degrees."""
    out = np.array([1.0, 0.0, 0.0, 0.0])
    for axis, angle in zip(((0, 0, 1), (0, 1, 0), (1, 0, 0)), euler_deg, strict=True):
        q = np.zeros(4)
        mujoco.mju_axisAngle2Quat(q, np.array(axis, float), np.deg2rad(angle))
        res = np.zeros(4)
        mujoco.mju_mulQuat(res, out, q)
        out = res
    return out


def _quat_mat(quat: np.ndarray) -> np.ndarray:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)


def _mul_quat(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    res = np.zeros(4)
    mujoco.mju_mulQuat(res, a, b)
    return res


def _neg_quat(q: np.ndarray) -> np.ndarray:
    res = np.zeros(4)
    mujoco.mju_negQuat(res, q)
    return res


class Kitchen:
    """One compiled kitchen: its MJCF text, model and data, the model's values before any
    variation, its compiled sleep policy and its body names (looked up once, not per sample)."""

    def __init__(self, xml: str) -> None:
        self.xml = xml
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self.base = scene.SceneBase(self.model)
        if SLEEP:
            self.model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
            self.model.opt.sleep_tolerance = SLEEP_TOLERANCE
        self.sleep_policy = self.model.tree_sleep_policy.copy()
        self.body_names = [self.model.body(b).name for b in range(self.model.nbody)]


def _check_same_layout(full: mujoco.MjModel, static: mujoco.MjModel) -> None:
    """Raise unless ``static`` is ``full`` with the dough's node bodies (which come last)
    replaced by one static body with one geom (also last): the ids the sim computes once on
    ``full`` then index either model alike."""
    sizes = ("nsite", "neq", "nu", "nmocap", "ncam", "nlight", "nmat", "ntex", "nsensor")
    wrong = [n for n in sizes if getattr(full, n) != getattr(static, n)]
    if static.ngeom != full.ngeom + 1 or static.nflex != 0 or static.njnt > full.njnt:
        wrong.append("ngeom, nflex or njnt")
    shared = static.nbody - 1
    if [full.body(b).name for b in range(shared)] != [static.body(b).name for b in range(shared)]:
        wrong.append("body names")
    for name in ("geom_bodyid", "jnt_qposadr", "jnt_dofadr", "jnt_bodyid", "sensor_historyadr"):
        a, b = getattr(full, name), getattr(static, name)
        n = min(len(a), len(b))
        if not np.array_equal(a[:n], b[:n]):
            wrong.append(name)
    if wrong:
        raise RuntimeError(
            f"the static-dough kitchen differs from the simulated one in {', '.join(wrong)}: "
            "ids computed on one would index the other wrongly"
        )


def _check_hand_subtree(model: mujoco.MjModel, hand: int, hand_geoms: list[int]) -> None:
    """Raise unless the hand's subtree collides with exactly ``hand_geoms``: the contact
    sensors match the hand by its subtree, the Python check by those geoms."""
    inside = [b for b in range(model.nbody) if _descends(model, b, hand)]
    colliding = {
        g
        for b in inside
        for g in _geoms_of(model, b)
        if model.geom_contype[g] or model.geom_conaffinity[g]
    }
    expected = {g for g in hand_geoms if model.geom_contype[g] or model.geom_conaffinity[g]}
    if colliding != expected:
        raise RuntimeError(
            "the hand's subtree collides with other geoms than the hand and its fingers: "
            "the contact sensors (subtree1='hand') would see contacts the physics does not"
        )


def _descends(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body > 0:
        if body == ancestor:
            return True
        body = int(model.body_parentid[body])
    return body == ancestor


def _touch_history(model: mujoco.MjModel, sensors: list[int]) -> tuple[np.ndarray, int]:
    """Where the contact sensors' histories keep their values in ``data.history``: indices
    (sensors, samples, 2: found, distance) and the first sensor's cursor (its newest sample;
    every sensor's history advances with each step alike). A sensor's history is [user slot,
    cursor, nsample times, nsample values of its dim]."""
    n = int(model.sensor_history[sensors[0], 0])
    bad = [
        model.sensor(s).name
        for s in sensors
        if model.sensor_history[s, 0] != n or model.sensor_dim[s] != 2
    ]
    if bad or n < 1:
        raise RuntimeError(f"contact sensors {bad} need one history length and 2 values each")
    adr = model.sensor_historyadr[sensors].astype(int)
    values = adr[:, None, None] + 2 + n + 2 * np.arange(n)[None, :, None] + np.arange(2)
    return values, int(adr[0]) + 1


def _flat_pairs(mask: np.ndarray) -> np.ndarray:
    """``mask`` ((n + 1) x (n + 1), index -1 a flex side) as a flat table indexed by
    ``g1 * (n + 1) + g2`` for contact geoms g1, g2 in [-1, n - 1]: those codes are distinct, and
    the negative ones (a flex first) wrap to the table's end, which no other code reaches. One
    gather per physics step replaces a two-array fancy index (the check runs after each step)."""
    size = len(mask)
    ids = np.arange(-1, size - 1)
    flat = np.zeros(size * size, bool)
    flat[ids[:, None] * size + ids[None, :]] = mask[ids[:, None], ids[None, :]]
    return flat


class KitchenSim:
    """The kitchen's two compiled models (the dough simulated, the dough static) and the
    task-specific physics the env needs. ``model``, ``data``, ``base`` and ``xml`` are those of
    the kitchen the current episode runs on: :meth:`reset` switches them (read them after a
    reset, never keep them across one). Ids are computed once and index both models alike.
    ``dough_always``: simulate the dough in every episode, as before (for comparisons).
    ``python_contacts``: check active-passive contact in Python after every physics step, as
    before the contact sensors (for comparisons; the dough's episodes always do)."""

    def __init__(self, dough_always: bool = False, python_contacts: bool = False) -> None:
        self.dough_always = dough_always
        self.python_contacts = python_contacts
        simulated = Kitchen(scene.compose_xml(dough="simulated"))
        m, d = simulated.model, simulated.data
        self.dough_qpos = [
            (int(m.jnt_qposadr[m.body_jntadr[m.body(name).id]]), qpos)
            for name, qpos in settled_dough().items()
        ]
        for adr, qpos in self.dough_qpos:
            d.qpos[adr : adr + len(qpos)] = qpos
        mujoco.mj_kinematics(m, d)  # poses only: the skin needs no contacts
        mujoco.mj_flex(m, d)
        skin = dough_skin(m, d)  # the settled dough as drawn: the static kitchen draws it so
        static = Kitchen(scene.compose_xml(dough="static", dough_skin=skin))
        _check_same_layout(m, static.model)
        self.kitchens = {True: simulated, False: static}
        self._use(True)
        self.hand = m.body("hand").id
        self.mocap = int(m.body_mocapid[m.body("hand_mocap").id])
        self.grasp_site = m.site("hand_grasp").id
        self.eq_weld = m.equality("grasp_weld").id
        self.eq_connect = m.equality("grasp_connect").id
        self.cut_eqs = [m.equality(f"cut_{i}").id for i in range(len(scene.LOAF_SLICES) - 1)]
        self.slices = [m.body(f"loaf_{i}").id for i in range(len(scene.LOAF_SLICES))]
        self.dough_flex = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_FLEX, "dough")
        self.graspable = np.array([m.body(n).id for n in scene.GRASPABLE])
        self.handles = [(m.body(b).id, m.site(s).id) for b, s in scene.HANDLES.items()]
        self.finger_acts = [m.actuator("finger_l_act").id, m.actuator("finger_r_act").id]
        self.finger_qpos = [
            m.jnt_qposadr[m.joint(n).id] for n in ("finger_l_slide", "finger_r_slide")
        ]
        self._finger_ids = np.array(self.finger_qpos, int)
        self.hand_geoms = list(_geoms_of(m, self.hand))
        for finger in ("finger_l", "finger_r"):
            self.hand_geoms += list(_geoms_of(m, m.body(finger).id))
        _check_hand_subtree(m, self.hand, self.hand_geoms)
        self.touch_sensors = [m.sensor(f"touch_{i}").id for i in range(scene.TOUCH_SLOTS)]
        self._touch_values, self._touch_cursor = _touch_history(m, self.touch_sensors)
        self._touch_pairs = 0
        self.knife_tip = m.site("knife_tip").id
        self.dough_trees = sorted(
            {int(m.body_treeid[b]) for b in range(m.nbody) if m.body(b).name.startswith("dough_")}
        )
        self.task: Setup | None = None
        self.grip = 0.0
        self.held_body = -1
        self.held_handle = -1
        self._contact_since = False
        self._depth_since = 0.0
        self._flex_rest: list[tuple[int, int, np.ndarray, float]] = []
        self._piece_welds: list[int] = []
        self._joint_kind, self._joint_dof = "", -1
        self.active_mask = np.zeros(m.ngeom + 1, bool)
        self._wrench = np.zeros(6)
        self._geom_owner = np.append(m.geom_bodyid, -1).astype(int)

    # ----- reset -------------------------------------------------------------------------

    def _use(self, dough_simulated: bool) -> None:
        """Run on the kitchen whose dough is simulated (True) or static (False)."""
        kitchen = self.kitchens[dough_simulated]
        self.dough_simulated = dough_simulated
        self.xml, self.model, self.data = kitchen.xml, kitchen.model, kitchen.data
        self.base, self.sleep_policy = kitchen.base, kitchen.sleep_policy
        self._body_names = kitchen.body_names

    def reset(self, task: Setup, rng: np.random.Generator, appearance: str = "train") -> None:
        """Pick the kitchen (the dough simulated only when the episode can touch it,
        :func:`dough_reachable`), vary its scene from ``rng`` (colours, lights and cameras from
        the ``appearance`` pool), arrange the task's start pose, and let it settle."""
        self._use(self.dough_always or dough_reachable(task))
        m, d = self.model, self.data
        var = scene.draw_variation(m, rng, appearance)
        scene.apply_variation(m, self.base, var)
        # With sleeping on, mj_resetData is where the poses of static bodies (the fixtures the
        # variation just moved) are computed; steps do not recompute them. So the variation
        # goes into the model first, and the policy is the compiled one, whatever the last
        # episode left.
        m.tree_sleep_policy[:] = self.sleep_policy
        mujoco.mj_resetData(m, d)
        if self.dough_simulated:
            for adr, qpos in self.dough_qpos:
                d.qpos[adr : adr + len(qpos)] = qpos
        self.task = task
        self._place_rest(var)
        for joint, value in task.start.joints:
            d.qpos[m.jnt_qposadr[m.joint(joint).id]] = value
        self._place_loaf(task, var)
        mujoco.mj_forward(m, d)
        self._place_passive(task)
        mujoco.mj_forward(m, d)
        self._select_passive(task)
        self._keep_awake(task)
        hand_pos, hand_quat = self._hand_start(task, rng)
        self._set_free(self.hand, hand_pos, hand_quat)
        d.mocap_pos[self.mocap] = hand_pos
        d.mocap_quat[self.mocap] = hand_quat
        d.eq_active[self.eq_weld] = 0
        d.eq_active[self.eq_connect] = 0
        self.held_body = -1
        self.held_handle = -1
        closed = task.start.closed or task.start.held is not None
        if task.start.held is not None:
            held = m.body(task.start.held).id
            self._set_free(held, hand_pos, hand_quat)
            mujoco.mj_forward(m, d)
            self._weld(held)
            self._seat_passive(task, held)
        self.grip = 1.0 if closed else -1.0
        d.ctrl[self.finger_acts] = FINGER_CLOSED if closed else 0.0
        mujoco.mj_forward(m, d)
        mujoco.mj_step(m, d, nstep=SETTLE_STEPS)
        self._select_active(task)
        scene.aim_ego(m, self.base, var, (d.xpos[self.hand] + self.passive_pose()[0]) / 2)
        mujoco.mj_camlight(m, d)
        self.reset_sensing()

    def _set_free(self, body: int, pos: np.ndarray, quat: np.ndarray) -> None:
        """Put a free body at a pose, at rest."""
        m, d = self.model, self.data
        jnt = m.body_jntadr[body]
        adr, vadr = m.jnt_qposadr[jnt], m.jnt_dofadr[jnt]
        d.qpos[adr : adr + 3] = pos
        d.qpos[adr + 3 : adr + 7] = quat / np.linalg.norm(quat)
        d.qvel[vadr : vadr + 6] = 0.0

    def _place_rest(self, var: scene.Variation) -> None:
        """Free tools and items at their rest spots, jittered by the variation."""
        m = self.model
        for name in (*scene.TOOLS, *scene.ITEMS):
            body = m.body(name).id
            adr = m.jnt_qposadr[m.body_jntadr[body]]
            pos = m.qpos0[adr : adr + 3] + var.rest_offset[name]
            yaw = np.zeros(4)
            mujoco.mju_axisAngle2Quat(yaw, np.array([0.0, 0.0, 1.0]), var.rest_yaw[name])
            self._set_free(body, pos, _mul_quat(yaw, m.qpos0[adr + 3 : adr + 7]))

    def _loaf_plane_y(self, k: int) -> float:
        """Distance (m) along the loaf from its -y end to cut plane ``k``."""
        t = scene.LOAF_SLICES
        return sum(t[: k + 1]) + k * scene.LOAF_GAP + scene.LOAF_GAP / 2

    def _place_loaf(self, task: Setup, var: scene.Variation) -> None:
        """Put the loaf on the board; for a cut, the chosen plane over the board's -y edge."""
        m = self.model
        board = m.body_pos[m.body("board").id]
        top = board[2] + 0.02
        half_len = scene.BOARD_HALF_LENGTH
        if task.start.cut_plane is None:
            start_y = board[1] - self._loaf_plane_y(len(scene.LOAF_SLICES) - 1) / 2 + 0.0
        else:
            start_y = board[1] - half_len - self._loaf_plane_y(task.start.cut_plane)
        x = board[0] + var.rest_offset["loaf"][0]
        y = start_y
        for body, t in zip(self.slices, scene.LOAF_SLICES, strict=True):
            pos = np.array([x, y + t / 2, top + scene.LOAF_HALF_HEIGHT])
            self._set_free(body, pos, np.array([1.0, 0.0, 0.0, 0.0]))
            y += t + scene.LOAF_GAP

    def _place_passive(self, task: Setup) -> None:
        """Move the passive object to the sink or drawer when the task starts it there."""
        m, d = self.model, self.data
        if task.start.place not in ("sink", "drawer"):
            return
        body = m.body(task.passive).id
        floor = d.xpos[m.body(task.start.place).id].copy()
        height = scene.PLACE_HEIGHT[task.passive]
        floor[2] += scene.PLACE_FLOOR[task.start.place] + height
        self._set_free(body, floor, d.xquat[body].copy())

    def _seat_passive(self, task: Setup, tool: int) -> None:
        """Rest the passive object on the held tool when the task starts it there."""
        if task.start.place != "tool":
            return
        m, d = self.model, self.data
        seat = TOOL_SEATS[task.tool or ""]
        rot = d.xmat[tool].reshape(3, 3)
        pos = d.xpos[tool] + rot @ np.asarray(seat) + (0.0, 0.0, scene.PLACE_HEIGHT[task.passive])
        self._set_free(m.body(task.passive).id, pos, d.xquat[tool].copy())
        mujoco.mj_forward(m, d)

    def _select_passive(self, task: Setup) -> None:
        """Find the passive object's bodies (the severed piece, the moving part) and geoms."""
        m = self.model
        if task.passive == "loaf":
            k = task.start.cut_plane
            bodies = self.slices[: k + 1] if k is not None else self.slices
            self.cut_planes = [k] if k is not None else []
        else:
            bodies = [] if task.passive == "dough" else [m.body(task.passive).id]
            self.cut_planes = []
        self.passive_bodies = bodies
        self._passive_ids = np.array(bodies, int)
        self._passive_mass = m.body_mass[self._passive_ids]
        self._passive_total = self._passive_mass.sum()
        self.passive_geoms = [g for b in bodies for g in _geoms_of(m, b)]
        self.passive_flex = self.dough_flex if task.passive == "dough" else -1
        self.passive_joint = -1
        if bodies and m.body_jntnum[bodies[0]] == 1:
            jnt = m.body_jntadr[bodies[0]]
            if int(m.jnt_type[jnt]) != int(mujoco.mjtJoint.mjJNT_FREE):
                self.passive_joint = int(m.jnt_qposadr[jnt])

    def _keep_awake(self, task: Setup) -> None:
        """Sleep policy for this episode: the trees of the tool, the held body and the passive
        object (every loaf slice, the dough's nodes, an articulated part) never sleep; the rest
        keep the compiler's policy (resting tools and items may sleep; the hand never does)."""
        m = self.model
        m.tree_sleep_policy[:] = self.sleep_policy
        bodies = list(self.passive_bodies)
        if task.passive == "loaf":
            bodies = list(self.slices)
        for name in (task.tool, task.start.held):
            if name is not None:
                bodies.append(m.body(name).id)
        trees = {int(m.body_treeid[b]) for b in bodies if m.body_treeid[b] >= 0}
        if task.passive == "dough":
            trees.update(self.dough_trees)
        m.tree_sleep_policy[sorted(trees)] = int(mujoco.mjtSleepPolicy.mjSLEEP_NEVER)

    def _select_active(self, task: Setup) -> None:
        """The active unit's geoms (hand, plus the tool), and masks for vectorised contacts."""
        m = self.model
        self.tool_body = m.body(task.tool).id if task.tool is not None else self.hand
        geoms = list(self.hand_geoms)
        if task.tool is not None:
            geoms += list(_geoms_of(m, self.tool_body))
        self.active_geoms = geoms
        self._geom_owner = np.append(m.geom_bodyid, -1).astype(int)
        # pair_mask[g1, g2]: an active-passive pair; index -1 (the last row) is a flex side.
        active = np.zeros(m.ngeom + 1, bool)
        active[geoms] = True
        passive = np.zeros(m.ngeom + 1, bool)
        passive[self.passive_geoms] = True
        if self.passive_flex >= 0:
            passive[-1] = True  # the dough is the model's only flex
        self.pair_mask = np.outer(active, passive) | np.outer(passive, active)
        self._pair_flat = _flat_pairs(self.pair_mask)
        self._point_touch_sensors(task)
        self._pair_stride = np.array([m.ngeom + 1, 1], np.int32)
        self.overlap_pairs = [
            (a, p)
            for a in geoms
            for p in self.passive_geoms
            if self._admits(p) and not self._can_collide(a, p)
        ]
        if task.tool is not None:
            self.tip_site = m.site(f"{task.tool}_tip").id
        else:
            self.tip_site = self.grasp_site

    def _admits(self, geom: int) -> bool:
        """Whether the declared material of a geom (or of its body) admits the active unit."""
        m = self.model
        names = (m.geom(geom).name, m.body(int(m.geom_bodyid[geom])).name)
        return any(material_of(n) in ADMITTING_KINDS for n in names if n)

    def _can_collide(self, a: int, b: int) -> bool:
        m = self.model
        return bool(
            (m.geom_contype[a] & m.geom_conaffinity[b])
            or (m.geom_contype[b] & m.geom_conaffinity[a])
        )

    def anchor(self, task: Setup) -> tuple[np.ndarray, np.ndarray]:
        """The passive object's anchor point and frame (a rotation matrix) for start poses."""
        m, d = self.model, self.data
        if task.passive == "dough":
            return self._dough_verts().mean(axis=0), np.eye(3)
        if task.passive == "loaf":
            k = task.start.cut_plane
            first = d.xpos[self.slices[0]]
            if k is None:
                mid = np.mean([d.xpos[b] for b in self.slices], axis=0)
            else:
                mid = first.copy()
                mid[1] += self._loaf_plane_y(k) - scene.LOAF_SLICES[0] / 2
            mid[2] = first[2] + scene.LOAF_HALF_HEIGHT
            return mid, np.eye(3)
        name = task.passive
        if name in scene.GRIP_SITES:
            site = m.site(scene.GRIP_SITES[name]).id
            return d.site_xpos[site].copy(), d.xmat[m.body(name).id].reshape(3, 3).copy()
        if name == "bowl":
            return d.site_xpos[m.site("bowl_tip").id].copy(), np.eye(3)
        body = m.body(name).id
        return d.xpos[body].copy(), np.eye(3)

    def _hand_start(self, task: Setup, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Hand pose that puts the active tip at the task's start offset from the anchor."""
        m = self.model
        point, frame = self.anchor(task)
        offset = np.asarray(task.start.tip, float)
        if task.start.frame == "passive":
            offset = frame @ offset
        quat = _euler_quat(task.start.euler)
        tip_local = np.zeros(3)
        if task.tool is not None:
            tip_local = m.site_pos[m.site(f"{task.tool}_tip").id]
        target = point + offset + rng.uniform(-1, 1, 3) * START_JITTER
        return target - _quat_mat(quat) @ tip_local, quat

    # ----- control -----------------------------------------------------------------------

    def control(self, action: np.ndarray, dt: float) -> None:
        """Move the mocap target by the action's velocities and apply the grip."""
        d = self.data
        hand = d.xpos[self.hand]
        target = d.mocap_pos[self.mocap] + action[:3] * LINEAR_SPEED * dt
        target = np.clip(target, WORKSPACE_LOW, WORKSPACE_HIGH)
        lead = target - hand
        dist = float(np.linalg.norm(lead))
        if dist > MAX_LEAD:
            target = hand + lead * (MAX_LEAD / dist)
        d.mocap_pos[self.mocap] = target
        omega = action[3:6] * ANGULAR_SPEED * dt
        angle = float(np.linalg.norm(omega))
        if angle > 0:
            dq = np.zeros(4)
            mujoco.mju_axisAngle2Quat(dq, omega / angle, angle)
            quat = _mul_quat(dq, d.mocap_quat[self.mocap])
            d.mocap_quat[self.mocap] = quat / np.linalg.norm(quat)
        grip = float(action[6])
        if grip > 0 >= self.grip:
            self._grasp_nearest()
        elif grip <= 0 < self.grip:
            self.release()
        self.grip = grip
        d.ctrl[self.finger_acts] = FINGER_CLOSED if grip > 0 else 0.0

    def step(self, n: int) -> None:
        """Advance ``n`` physics steps, noting active-passive contact after each, then release
        any cut the blade has passed through. The contact sensors note it inside MuJoCo (up
        to TOUCH_HISTORY steps per ``mj_step`` call); the dough's episodes check in Python."""
        m, d = self.model, self.data
        if self._touch_pairs:
            while n > 0:
                k = min(n, scene.TOUCH_HISTORY)
                mujoco.mj_step(m, d, nstep=k)
                self._note_sensed(k)
                n -= k
        else:
            for _ in range(n):
                mujoco.mj_step(m, d)
                touching, depth = self._touching()
                if touching:
                    self._contact_since = True
                    self._depth_since = max(self._depth_since, depth)
        self._check_cuts()

    def _note_sensed(self, k: int) -> None:
        """Note the contact sensors' last ``k`` physics steps: any matching contact, and the
        deepest (most negative distance) of them."""
        history = self.data.history
        if k == scene.TOUCH_HISTORY:
            values = history[self._touch_values]
        else:
            newest = int(history[self._touch_cursor])
            rows = (newest - np.arange(k)) % scene.TOUCH_HISTORY
            values = history[self._touch_values[:, rows]]
        found = values[..., 0] > 0
        if found.any():
            self._contact_since = True
            self._depth_since = max(self._depth_since, float(-values[..., 1][found].min()))

    def _point_touch_sensors(self, task: Setup) -> None:
        """Point the contact sensors at this episode's pairs (the hand's subtree and the tool,
        each against every passive body), or leave the check to Python when a side is the
        dough's flex (which a contact sensor cannot match) or when asked to."""
        m = self.model
        self._touch_pairs = 0
        if self.python_contacts or self.passive_flex >= 0 or not self.passive_bodies:
            return
        sides = [(int(mujoco.mjtObj.mjOBJ_XBODY), self.hand)]
        if task.tool is not None:
            sides.append((int(mujoco.mjtObj.mjOBJ_BODY), self.tool_body))
        pairs = [(side, body) for side in sides for body in self.passive_bodies]
        if len(pairs) > len(self.touch_sensors):
            raise RuntimeError(f"{len(pairs)} contact pairs, {len(self.touch_sensors)} sensors")
        for i, sensor in enumerate(self.touch_sensors):
            (objtype, objid), body = pairs[min(i, len(pairs) - 1)]  # repeats change nothing
            m.sensor_objtype[sensor], m.sensor_objid[sensor] = objtype, objid
            m.sensor_reftype[sensor] = int(mujoco.mjtObj.mjOBJ_BODY)
            m.sensor_refid[sensor] = body
        self._touch_pairs = len(pairs)

    def _grasp_nearest(self) -> None:
        """Weld the nearest free graspable, or connect the nearest handle, within reach."""
        d = self.data
        here = d.site_xpos[self.grasp_site]
        best, best_dist, is_handle = -1, GRASP_REACH, False
        dists = np.linalg.norm(d.xpos[self.graspable] - here, axis=1)
        for body, dist in zip(self.graspable, dists, strict=True):
            if dist < best_dist and body != self.held_body:
                best, best_dist, is_handle = int(body), float(dist), False
        for body, site in self.handles:
            dist = float(np.linalg.norm(d.site_xpos[site] - here))
            if dist < best_dist:
                best, best_dist, is_handle = body, dist, True
        if best < 0 or self.held_body >= 0:
            return
        if is_handle:
            self._connect(best)
        else:
            self._weld(best)

    def _weld(self, body: int) -> None:
        """Hold ``body`` rigidly at its current pose relative to the hand."""
        m, d = self.model, self.data
        p1, q1 = d.xpos[self.hand], d.xquat[self.hand]
        p2, q2 = d.xpos[body], d.xquat[body]
        m.eq_obj2id[self.eq_weld] = body
        data = m.eq_data[self.eq_weld]
        data[0:3] = 0.0
        data[3:6] = _quat_mat(q1).T @ (p2 - p1)
        data[6:10] = _mul_quat(_neg_quat(q1), q2)
        data[10] = 1.0
        d.eq_active[self.eq_weld] = 1
        self.held_body = body

    def _connect(self, body: int) -> None:
        """Hold ``body`` (a handle) at the hand's grasp point, leaving rotation free."""
        m, d = self.model, self.data
        here = d.site_xpos[self.grasp_site]
        m.eq_obj2id[self.eq_connect] = body
        data = m.eq_data[self.eq_connect]
        data[0:3] = d.xmat[self.hand].reshape(3, 3).T @ (here - d.xpos[self.hand])
        data[3:6] = d.xmat[body].reshape(3, 3).T @ (here - d.xpos[body])
        d.eq_active[self.eq_connect] = 1
        self.held_handle = body

    def release(self) -> None:
        """Let go of whatever the hand holds."""
        self.data.eq_active[self.eq_weld] = 0
        self.data.eq_active[self.eq_connect] = 0
        self.held_body = -1
        self.held_handle = -1

    def _check_cuts(self) -> None:
        """Release a loaf weld once the held knife's edge has passed through its plane."""
        if not self.cut_planes or self.held_body != self.model.body("knife").id:
            return
        d = self.data
        edge = d.site_xpos[self.knife_tip]
        for k in self.cut_planes:
            eq = self.cut_eqs[k]
            if not d.eq_active[eq]:
                continue
            body = self.slices[k]
            local = d.xmat[body].reshape(3, 3).T @ (edge - d.xpos[body])
            plane = scene.LOAF_SLICES[k] / 2 + scene.LOAF_GAP / 2
            if (
                abs(local[1] - plane) < CUT_PLANE_TOLERANCE
                and abs(local[0]) < BLADE_HALF_LENGTH
                and local[2] < -scene.LOAF_HALF_HEIGHT + CUT_DEPTH_MARGIN
            ):
                d.eq_active[eq] = 0

    # ----- sensing -----------------------------------------------------------------------

    def _dough_verts(self) -> np.ndarray:
        m, d = self.model, self.data
        adr, num = m.flex_vertadr[self.dough_flex], m.flex_vertnum[self.dough_flex]
        return d.flexvert_xpos[adr : adr + num]

    def passive_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Centre (mass-weighted) and orientation of the passive object."""
        d = self.data
        if not self.passive_bodies:
            return self._dough_verts().mean(axis=0), np.array([1.0, 0.0, 0.0, 0.0])
        ids = self._passive_ids
        centre = (d.xipos[ids] * self._passive_mass[:, None]).sum(0) / self._passive_total
        return centre, d.xquat[ids[0]].copy()

    def _touching(self) -> tuple[bool, float]:
        """Whether the contact list has an active-passive contact now and its deepest depth."""
        d = self.data
        if not d.ncon:
            return False, 0.0
        contact = d.contact
        hit = self._pair_flat[contact.geom @ self._pair_stride]
        if not np.count_nonzero(hit):
            return False, 0.0
        return True, max(0.0, float(-contact.dist[hit].min()))

    def contact_force(self) -> float:
        """Total normal force (N) of the active-passive contacts in the contact list now."""
        d = self.data
        if not d.ncon:
            return 0.0
        geom = d.contact.geom
        force = 0.0
        for i in np.flatnonzero(self.pair_mask[geom[:, 0], geom[:, 1]]):
            mujoco.mj_contactForce(self.model, d, i, self._wrench)
            force += self._wrench[0]
        return float(force)

    def sample(self) -> dict[str, np.ndarray | float | bool | int]:
        """One trajectory sample, every field measured from the physics state.

        Contact and contact depth cover every physics step since the last sample (a pushed
        plate bounces ahead of the hand between steps); the depth inside regions the active
        unit passes through (the loaf, the patty, the bowl's contents) is measured now.
        """
        m, d = self.model, self.data
        contact, depth = self._touching()
        contact, depth = contact or self._contact_since, max(depth, self._depth_since)
        force = self.contact_force()
        touched = self._touched_now()
        if self._contact_since:
            touched.update(self.passive_bodies or [-1])
        self._contact_since, self._depth_since = False, 0.0
        for g1, g2 in self.overlap_pairs:
            gap = mujoco.mj_geomDistance(m, d, g1, g2, 0.01, None)
            if gap < 0:
                contact = True
                depth = max(depth, -gap)
                touched.add(int(m.geom_bodyid[g2]))
        passive_pos, passive_quat = self.passive_pose()
        joint_pos = joint_vel = 0.0
        if self._joint_kind:
            joint_pos = float(d.qpos[self.passive_joint])
            joint_vel = float(d.qvel[self._joint_dof])
        return {
            "active_pos": d.xpos[self.hand].copy(),
            "active_quat": d.xquat[self.hand].copy(),
            "passive_pos": passive_pos,
            "passive_quat": passive_quat,
            "contact": contact,
            "penetration": depth,
            "deformation": self.deformation(),
            "pieces": self.pieces(),
            "force": force,
            "joint_pos": joint_pos,
            "joint_vel": joint_vel,
            "joint_kind": self._joint_kind,
            "touched": [self._owner_name(b) for b in sorted(touched)],
        }

    def reset_sensing(self) -> None:
        """Note what sensing compares against once an episode's objects are chosen: the rest
        shape of the flexes of the active unit and the passive object, the welds holding the
        passive object's pieces together, the passive part's own joint; clear per-step notes."""
        m, d = self.model, self.data
        names = {m.body(b).name for b in self.passive_bodies}
        if self.passive_flex >= 0:
            names.add(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_FLEX, self.passive_flex))
        self._flex_rest = []
        for f in range(m.nflex):
            if mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_FLEX, f) in names:
                adr, num = int(m.flex_vertadr[f]), int(m.flex_vertnum[f])
                rest = d.flexvert_xpos[adr : adr + num].copy()
                size = float(np.ptp(rest, axis=0).max())
                self._flex_rest.append((adr, num, rest, size))
        bodies = set(self.passive_bodies)
        weld = int(mujoco.mjtEq.mjEQ_WELD)
        self._piece_welds = [
            e
            for e in range(m.neq)
            if int(m.eq_type[e]) == weld
            and e not in (self.eq_weld, self.eq_connect)
            and d.eq_active[e]
            and (int(m.eq_obj1id[e]) in bodies or int(m.eq_obj2id[e]) in bodies)
        ]
        self._joint_kind, self._joint_dof = "", -1
        if self.passive_joint >= 0:
            jnt = int(m.body_jntadr[self.passive_bodies[0]])
            kind = int(m.jnt_type[jnt])
            self._joint_kind = "hinge" if kind == int(mujoco.mjtJoint.mjJNT_HINGE) else "slide"
            self._joint_dof = int(m.jnt_dofadr[jnt])
        self.active_mask = np.zeros(m.ngeom + 1, bool)
        self.active_mask[self.active_geoms] = True
        self._contact_since, self._depth_since = False, 0.0

    def _touched_now(self) -> set[int]:
        """Bodies (-1: the flex) in contact with the active unit in the contact list now."""
        d = self.data
        if not d.ncon:
            return set()
        geom = d.contact.geom
        side = self.active_mask[geom]
        touch = side[:, 0] != side[:, 1]
        other = np.where(side[touch, 0], geom[touch, 1], geom[touch, 0])
        return set(self._geom_owner[other].tolist())

    def _owner_name(self, body: int) -> str:
        """A touched body's name; -1 stands for a flex (the model's only flex is the dough)."""
        if body < 0:
            return mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_FLEX, 0) or "flex"
        return self._body_names[body]

    def deformation(self) -> float:
        """The largest shape change of the passive object's flexes: the largest vertex
        displacement from the rest shape, after removing the best rigid motion (Kabsch), over
        the flex's size; 0 for rigid bodies."""
        d = self.data
        worst = 0.0
        for adr, num, rest, size in self._flex_rest:
            now = d.flexvert_xpos[adr : adr + num]
            a, b = rest - rest.mean(axis=0), now - now.mean(axis=0)
            u, _, vt = np.linalg.svd(b.T @ a)
            if np.linalg.det(u @ vt) < 0:
                u[:, -1] = -u[:, -1]
            moved = np.linalg.norm(b - a @ (u @ vt).T, axis=1).max()
            worst = max(worst, float(moved) / size)
        return worst

    def pieces(self) -> int:
        """Separate pieces of the passive object: 1 + the welds that held its pieces together
        at the episode's start and have released since (a cut), whichever object it is."""
        d = self.data
        return 1 + sum(1 for e in self._piece_welds if not d.eq_active[e])

    def hand_velocity(self) -> np.ndarray:
        """The hand's world-frame (angular, linear) velocity, 6 values."""
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(
            self.model, self.data, int(mujoco.mjtObj.mjOBJ_BODY), self.hand, vel, 0
        )
        return vel

    def finger_opening(self) -> float:
        """Mean finger closure (m, 0 open)."""
        return float(np.mean(self.data.qpos[self._finger_ids]))
