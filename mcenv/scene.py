"""The kitchen scene: composes the MJCF from parts and applies per-seed variation.

Composition follows dm_control's composer: fixtures, tools and items are small entities, each
an MJCF part under ``assets/`` (the loaf and the dough are generated here, since their shape is a
parameter). :func:`compose_xml` merges them into one model; it draws nothing at random, so the
same arguments always give the same bytes. :func:`draw_variation` draws a :class:`Variation`
(placement, colours, surface textures, lighting, camera jitter) from a
``numpy.random.Generator`` the caller passes in, and :func:`apply_variation` writes it into a
compiled model without recompiling.
"""

from __future__ import annotations

import importlib.resources
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np

FIXTURES: tuple[str, ...] = ("unit", "stove", "sink", "board")
"""Static furniture parts (one MJCF file each)."""

TOOLS: tuple[str, ...] = ("knife", "turner", "spoon", "whisk", "cup", "shaker", "sponge", "towel")
"""Free bodies the hand can hold as its active tool."""

ITEMS: tuple[str, ...] = ("plate", "patty", "bowl")
"""Free items read from MJCF parts; the loaf and the dough are generated."""

GRASPABLE: tuple[str, ...] = (*TOOLS, "plate", "patty")
"""Free bodies a grip welds to the hand (held rigidly, pose written into the weld)."""

HANDLES: dict[str, str] = {"door": "door_grip", "drawer": "drawer_grip"}
"""Articulated parts a grip connects to at a point (a ball joint: the hand keeps its own
orientation while the part turns), by the site that marks the handle. The knob and the button
are pushed, not grasped."""

GRIP_SITES: dict[str, str] = {
    **HANDLES,
    "knob": "knob_grip",
    "knob_2": "knob_2_grip",
    "button": "button_grip",
    "button_2": "button_2_grip",
}
"""The site that marks each articulated part's handle: the anchor of a task's start pose."""

LOAF_SLICES: tuple[float, ...] = (0.014, 0.03, 0.03, 0.03, 0.05)
"""Slice thicknesses along y (m): a thin heel (peel, scrape), then cut-sized slices."""

LOAF_HALF_WIDTH = 0.045
"""Half the loaf's width along x (m)."""

LOAF_HALF_HEIGHT = 0.035
"""Half the loaf's height (m)."""

LOAF_GAP = 0.001
"""Gap between slices (m): no slice-slice contacts, which measured.md shows costs most."""

TOUCH_SLOTS = 2 * len(LOAF_SLICES)
"""Contact sensors (``touch_0``...) that the physics points, per episode, at one active side (the
hand's subtree, or the tool) and one passive body each: two sides times up to every loaf slice."""

TOUCH_HISTORY = 20
"""Physics steps each contact sensor keeps (MuJoCo's sensor history): one control step at the
env's default frame_skip, so a control step's contacts are read at once after ``mj_step``
instead of after every physics step."""

DOUGH_COUNT = 4
"""Flex grid points per side: the 4^3 trilinear box mujoco-notes.md found well behaved."""

DOUGH_SPACING = 0.018
"""Grid spacing (m): a 5.4 cm cube the two fingers (8.6 cm open) can close on."""

DOUGH_YOUNG = 3.0e3
"""Young's modulus (Pa): soft enough that a finger press compresses it by tens of percent."""

DOUGH_REST = (0.2, 0.25, 0.93)
"""Where the dough's grid is placed (m). Its bottom layer is pinned and its counter contacts
are off (collision bit 16): mujoco-notes.md measured that this cuts its step cost about 4x."""

COUNTER_TOP = 0.9
"""Height of the counter's top surface (m)."""

BOARD_HALF_LENGTH = 0.18
"""Half the cutting board's length along y (m), from assets/board.xml."""

DOUGH_SIZE = DOUGH_SPACING * (DOUGH_COUNT - 1)
"""Edge of the dough cube (m): deformation is vertex displacement over this."""

PLACE_FLOOR: dict[str, float] = {"sink": 0.006, "drawer": 0.008}
"""Height (m) of the floor of the sink and of the drawer above their body origins."""

PLACE_HEIGHT: dict[str, float] = {
    "plate": 0.0045,
    "cup": 0.046,
    "shaker": 0.041,
    "spoon": 0.012,
    "knife": 0.013,
    "patty": 0.0075,
}
"""Height (m) of an object's origin above the surface it rests on."""

LIGHTS: tuple[tuple[str, tuple[float, float, float], tuple[float, float, float]], ...] = (
    ("key", (0.1, -0.4, 2.3), (0.75, 0.75, 0.72)),
    ("fill", (-0.6, 0.6, 2.0), (0.3, 0.3, 0.33)),
)
"""Lights: name, position, diffuse colour; both point at the counter."""

CAMERAS: tuple[tuple[str, tuple[float, float, float], tuple[float, float, float], float], ...] = (
    ("ego", (-0.42, 0.0, 1.62), (0.28, 0.0, 0.9), 70.0),
    ("third", (0.7, -1.15, 1.5), (0.2, 0.0, 0.95), 55.0),
    ("top", (0.28, 0.0, 2.3), (0.28, 0.0, 0.9), 50.0),
)
"""Cameras: name, position, look-at point, vertical field of view (degrees). ``ego`` is
head-mounted (EPIC-KITCHENS style, looking down and forward), ``third`` across the counter."""

CAMERA_NAMES: tuple[str, ...] = tuple(c[0] for c in CAMERAS)

EGO_DISTANCE = 0.5
"""Metres from the head-mounted ``ego`` camera to the point it looks at. A person watches what
their hands do: at each reset ``ego`` turns to the midpoint of the hand and the passive object,
from its base direction, so the manipulation fills the frame as in EPIC-KITCHENS (from the
base pose, a metre away, the hand was about 10 px across at 112 px)."""

EGO_FOVY = 62.0
"""Vertical field of view of the gaze-following ``ego`` camera (degrees)."""

POSITION_JITTER = 0.015
"""Per-seed placement jitter of free bodies and fixtures (m, uniform +-)."""

YAW_JITTER = 0.25
"""Per-seed yaw jitter of resting tools and items (rad, uniform +-)."""

CAMERA_POS_JITTER = 0.02
"""Per-seed camera position jitter (m, uniform +-)."""

CAMERA_ANGLE_JITTER = 0.035
"""Per-seed camera orientation jitter (rad, about 2 degrees, uniform +-)."""

COLOUR_JITTER = 0.08
"""Per-seed material colour jitter (additive per channel, uniform +-)."""

LIGHT_POS_JITTER = 0.3
"""Per-seed light position jitter (m, uniform +-)."""

LIGHT_SCALE = (0.8, 1.15)
"""Per-seed range of the light intensity multiplier (the ``train`` pool)."""


def _asset_text(name: str) -> str:
    """Read an MJCF part from the ``mcenv.assets`` package."""
    return importlib.resources.files("mcenv.assets").joinpath(name).read_text()


def _merge(root: ET.Element, part: ET.Element) -> None:
    """Append each section of ``part`` (worldbody, asset, equality...) to the same in ``root``."""
    for section in part:
        target = root.find(section.tag)
        if target is None:
            target = ET.SubElement(root, section.tag)
        target.extend(list(section))


def _fmt(values: tuple[float, ...] | np.ndarray) -> str:
    """Format numbers for MJCF with a fixed precision, so output bytes are stable."""
    return " ".join(f"{float(v):.6g}" for v in values)


def look_at_xyaxes(pos: tuple[float, ...], target: tuple[float, ...]) -> np.ndarray:
    """Camera x and y axes (MJCF ``xyaxes``) for a camera at ``pos`` looking at ``target``."""
    forward = np.asarray(target, float) - np.asarray(pos, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, (0.0, 0.0, 1.0))
    if np.linalg.norm(right) < 1e-6:
        right = np.array([0.0, -1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return np.concatenate([right, up])


def _touch_sensors(root: ET.Element) -> None:
    """Add the TOUCH_SLOTS contact sensors: whether a matching contact exists and its least
    distance, at each of the last TOUCH_HISTORY physics steps. They match the hand and the
    world until the physics points them at an episode's active and passive bodies."""
    sensor = root.find("sensor")
    if sensor is None:
        sensor = ET.SubElement(root, "sensor")
    for i in range(TOUCH_SLOTS):
        ET.SubElement(
            sensor,
            "contact",
            name=f"touch_{i}",
            subtree1="hand",
            body2="world",
            data="found dist",
            reduce="mindist",
            num="1",
            nsample=str(TOUCH_HISTORY),
        )


def _loaf(worldbody: ET.Element, equality: ET.Element) -> None:
    """Add the loaf: free slices along y chained by welds ``cut_0..`` that a cut releases."""
    y = 0.0
    x0, y0, z0 = 0.17, -0.25, COUNTER_TOP + 0.02 + LOAF_HALF_HEIGHT
    for i, t in enumerate(LOAF_SLICES):
        body = ET.SubElement(
            worldbody, "body", name=f"loaf_{i}", pos=_fmt((x0, y0 + y + t / 2, z0))
        )
        ET.SubElement(body, "freejoint", name=f"loaf_{i}_free")
        ET.SubElement(
            body,
            "geom",
            name=f"loaf_{i}_geom",
            type="box",
            size=_fmt((LOAF_HALF_WIDTH, t / 2, LOAF_HALF_HEIGHT)),
            material="bread",
            density="300",
            contype="2",
            conaffinity="1",
        )
        y += t + LOAF_GAP
    for i in range(len(LOAF_SLICES) - 1):
        ET.SubElement(
            equality,
            "weld",
            name=f"cut_{i}",
            body1=f"loaf_{i}",
            body2=f"loaf_{i + 1}",
            solref="0.004 1",
        )


def _dough(worldbody: ET.Element) -> None:
    """Add the squeezable dough: a trilinear flex box (``<composite>`` is gone in MuJoCo 4)."""
    flex = ET.SubElement(
        worldbody,
        "flexcomp",
        name="dough",
        type="grid",
        count=_fmt((DOUGH_COUNT,) * 3),
        spacing=_fmt((DOUGH_SPACING,) * 3),
        pos=_fmt(DOUGH_REST),
        dim="3",
        dof="trilinear",
        radius="0.001",
        mass="0.08",
        material="dough",
    )
    ET.SubElement(flex, "elasticity", young=f"{DOUGH_YOUNG:g}", poisson="0.3", damping="0.002")
    ET.SubElement(
        flex,
        "contact",
        condim="3",
        solref="0.01 1",
        selfcollide="none",
        contype="16",
        conaffinity="16",
    )
    last = 1  # trilinear: pins index the 2x2x2 corner nodes, not the vertex grid
    ET.SubElement(flex, "pin", gridrange=_fmt((0, 0, 0, last, last, 0)))


def _static_dough(root: ET.Element, worldbody: ET.Element, skin: DoughSkin) -> None:
    """Add the dough drawn, not simulated: a mesh of ``skin`` in a body without joints (static:
    no DOFs), its geom in no collision. Each triangle has its own three vertices and normals, so
    it is shaded as MuJoCo shades the flex's skin."""
    faces, normals = (np.asarray(a, float) for a in skin)
    if faces.ndim != 3 or faces.shape[1:] != (3, 3) or normals.shape != faces.shape:
        raise ValueError(
            f"the dough's skin must be triangles and their normals, both (T, 3, 3); got "
            f"{faces.shape} and {normals.shape}"
        )
    asset = root.find("asset")
    assert asset is not None
    ET.SubElement(
        asset,
        "mesh",
        name="dough_skin",
        vertex=" ".join(f"{v:.9g}" for v in faces.reshape(-1)),
        normal=" ".join(f"{v:.9g}" for v in normals.reshape(-1)),
        face=" ".join(str(i) for i in range(3 * len(faces))),
        inertia="shell",
    )
    body = ET.SubElement(worldbody, "body", name="dough_static")
    ET.SubElement(
        body,
        "geom",
        name="dough_skin",
        type="mesh",
        mesh="dough_skin",
        material="dough",
        contype="0",
        conaffinity="0",
    )


def dough_xml() -> str:
    """The kitchen's options and materials with the dough alone (its counter contacts are off,
    its bottom pinned): a model that settles the dough's shape in milliseconds."""
    root = ET.fromstring(_asset_text("kitchen.xml"))
    worldbody = root.find("worldbody")
    assert worldbody is not None
    for child in list(worldbody):
        worldbody.remove(child)
    _dough(worldbody)
    return ET.tostring(root, encoding="unicode")


DOUGH_MODES: tuple[str, ...] = ("none", "simulated", "static")
"""How :func:`compose_xml` includes the dough: not at all; as the simulated flex (its 12 node
DOFs, its elasticity and its flex kinematics cost step time in every episode, touched or not);
or ``static``, a mesh of a given skin (the settled flex's, as MuJoCo draws it) in a body without
joints and in no collision: drawn, never simulated. The dough comes last in either (the flex's
node bodies, or the static body and its one geom), so a static and a simulated kitchen share
every other body, geom, joint, site and material id."""

DoughSkin = tuple[np.ndarray, np.ndarray]
"""A drawn surface: triangles (T, 3, 3; world frame, m) and each corner's normal (T, 3, 3)."""


def compose_xml(dough: str = "none", dough_skin: DoughSkin | None = None) -> str:
    """The whole kitchen as MJCF text, with the dough as ``dough`` says (DOUGH_MODES); a
    ``static`` dough is drawn as ``dough_skin``."""
    if dough not in DOUGH_MODES:
        raise ValueError(f"dough must be one of {', '.join(DOUGH_MODES)}; got {dough!r}")
    if (dough == "static") != (dough_skin is not None):
        raise ValueError("dough_skin is given exactly when dough is 'static'")
    root = ET.fromstring(_asset_text("kitchen.xml"))
    for name in (*FIXTURES, *TOOLS, *ITEMS, "hand"):
        _merge(root, ET.fromstring(_asset_text(f"{name}.xml")))
    worldbody = root.find("worldbody")
    equality = root.find("equality")
    assert worldbody is not None and equality is not None
    _loaf(worldbody, equality)
    if dough == "simulated":
        _dough(worldbody)
    elif dough_skin is not None:
        _static_dough(root, worldbody, dough_skin)
    _touch_sensors(root)
    for name, pos, diffuse in LIGHTS:
        ET.SubElement(
            worldbody,
            "light",
            name=name,
            pos=_fmt(pos),
            dir=_fmt(np.array((0.28, 0.0, COUNTER_TOP)) - np.array(pos)),
            diffuse=_fmt(diffuse),
            castshadow="false",
        )
    for name, pos, target, fovy in CAMERAS:
        ET.SubElement(
            worldbody,
            "camera",
            name=name,
            pos=_fmt(pos),
            xyaxes=_fmt(look_at_xyaxes(pos, target)),
            fovy=f"{fovy:g}",
        )
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


@dataclass(frozen=True)
class Variation:
    """One seed's draw: offsets and multipliers, applied on top of the composed model."""

    fixture_offset: dict[str, np.ndarray]
    rest_offset: dict[str, np.ndarray]
    rest_yaw: dict[str, float]
    material_rgb: dict[str, np.ndarray]
    surface_texture: dict[str, tuple[str, float]]
    light_offset: np.ndarray
    light_scale: np.ndarray
    camera_offset: np.ndarray
    camera_rotvec: np.ndarray


SURFACES: tuple[str, ...] = ("counter", "wall", "floor", "board", "wood", "cloth")
"""Materials whose texture is drawn per seed from the appearance's pool (TEXTURE_POOLS)."""

TEXTURE_POOLS: dict[str, tuple[tuple[str, float], ...]] = {
    "train": (
        ("tex_plain", 1.0),
        ("floor_tex", 6.0),
        ("tex_checker", 10.0),
        ("tex_speckle", 3.0),
        ("tex_gradient", 1.0),
        ("tex_grain", 4.0),
    ),
    "heldout": (("tex_tiles", 8.0), ("tex_cross", 6.0), ("tex_bold", 5.0)),
}
"""Per appearance: (texture name, repeats per metre) a surface may get; ``tex_plain`` is white
(no pattern). The pools share no texture, so held-out clips show surface patterns training
never sees. A surface always has a texture: one switched to none at run time was drawn with
the texture state the previous episode left, so frames depended on the process's history."""

APPEARANCES: tuple[str, ...] = ("train", "heldout")
"""Appearance pools. Colours, lights and camera jitter are drawn as base + jitter * v, with
``v`` uniform in [-1, 1] for ``train`` and with |v| uniform in [1, 2] (random sign) for
``heldout``: disjoint ranges, so held-out clips show colours, lighting and viewpoints that
training never sees (the env's ``ego`` view has ranges of its own, VIEW_RANGES). Placement is
drawn the same way for both (the physics does not change)."""


def _appearance_draw(
    rng: np.random.Generator, shape: int | tuple[int, ...], pool: str
) -> np.ndarray:
    """Values in [-1, 1] (``train``) or in [-2, -1] U [1, 2] (``heldout``)."""
    if pool == "train":
        return rng.uniform(-1.0, 1.0, shape)
    return rng.choice((-1.0, 1.0), shape) * rng.uniform(1.0, 2.0, shape)


def draw_variation(
    model: mujoco.MjModel, rng: np.random.Generator, appearance: str = "train"
) -> Variation:
    """Draw placement, colour, surface texture, lighting and camera jitter; uses only ``rng``."""
    if appearance not in APPEARANCES:
        raise ValueError(f"appearance must be one of {', '.join(APPEARANCES)}; got {appearance!r}")
    u = rng.uniform

    def look(shape: int | tuple[int, ...]) -> np.ndarray:
        return _appearance_draw(rng, shape, appearance)

    fixtures = {n: np.array([*u(-1, 1, 2) * POSITION_JITTER, 0.0]) for n in FIXTURES}
    free = (*TOOLS, *ITEMS, "loaf")
    rest = {n: np.array([*u(-1, 1, 2) * POSITION_JITTER, 0.0]) for n in free}
    yaw = {n: float(u(-1, 1) * YAW_JITTER) for n in free}
    materials = {
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_MATERIAL, i): look(3) * COLOUR_JITTER
        for i in range(model.nmat)
    }
    centre, half = (LIGHT_SCALE[0] + LIGHT_SCALE[1]) / 2, (LIGHT_SCALE[1] - LIGHT_SCALE[0]) / 2
    light_offset = look((model.nlight, 3)) * LIGHT_POS_JITTER
    light_scale = centre + half * look(model.nlight)
    camera_offset = look((model.ncam, 3)) * CAMERA_POS_JITTER
    camera_rotvec = look((model.ncam, 3)) * CAMERA_ANGLE_JITTER
    pool = TEXTURE_POOLS[appearance]
    textures = {n: pool[int(rng.integers(len(pool)))] for n in SURFACES}
    return Variation(
        fixture_offset=fixtures,
        rest_offset=rest,
        rest_yaw=yaw,
        material_rgb=materials,
        surface_texture=textures,
        light_offset=light_offset,
        light_scale=light_scale,
        camera_offset=camera_offset,
        camera_rotvec=camera_rotvec,
    )


def aim_ego(model: mujoco.MjModel, base: SceneBase, var: Variation, target: np.ndarray) -> None:
    """Point the model's own ``ego`` camera at ``target`` from EGO_DISTANCE along its base
    viewing direction, keeping the variation's position and angle jitter: the pose anyone
    rendering the model's cameras directly gets. The env renders its ``ego`` view from the
    episode's drawn :class:`EgoView` instead. Rendering only: physics never reads cameras."""
    cam = model.camera("ego").id
    _, base_pos, base_target, _ = CAMERAS[CAMERA_NAMES.index("ego")]
    back = np.asarray(base_pos, float) - np.asarray(base_target, float)
    pos = np.asarray(target, float) + back / np.linalg.norm(back) * EGO_DISTANCE
    pos = pos + var.camera_offset[cam]
    x, y = look_at_xyaxes(tuple(pos), tuple(target)).reshape(2, 3)
    mat = np.stack([x, y, np.cross(x, y)], axis=1).reshape(9)
    look = np.zeros(4)
    mujoco.mju_mat2Quat(look, mat)
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, _rotvec_quat(var.camera_rotvec[cam]), look)
    model.cam_pos[cam] = pos
    model.cam_quat[cam] = quat
    model.cam_fovy[cam] = EGO_FOVY


class SceneBase:
    """The compiled model's values before any variation, so each draw starts from the same."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.body_pos = model.body_pos.copy()
        self.mat_rgba = model.mat_rgba.copy()
        self.light_pos = model.light_pos.copy()
        self.light_diffuse = model.light_diffuse.copy()
        self.cam_pos = model.cam_pos.copy()
        self.cam_quat = model.cam_quat.copy()


def _rotvec_quat(rotvec: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation vector."""
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    angle = float(np.linalg.norm(rotvec))
    if angle > 0:
        mujoco.mju_axisAngle2Quat(quat, rotvec / angle, angle)
    return quat


def apply_variation(model: mujoco.MjModel, base: SceneBase, var: Variation) -> None:
    """Write a variation's fixture placement, colours, surface textures, lights and cameras into
    ``model``."""
    model.body_pos[:] = base.body_pos
    for name, offset in var.fixture_offset.items():
        model.body_pos[model.body(name).id] += offset
    model.mat_rgba[:] = base.mat_rgba
    for name, delta in var.material_rgb.items():
        i = model.material(name).id
        model.mat_rgba[i, :3] = np.clip(base.mat_rgba[i, :3] + delta, 0.0, 1.0)
    rgb = int(mujoco.mjtTextureRole.mjTEXROLE_RGB)
    for name, (texture, repeat) in var.surface_texture.items():
        i = model.material(name).id
        model.mat_texid[i, rgb] = model.texture(texture).id
        model.mat_texrepeat[i] = repeat
        model.mat_texuniform[i] = True
    model.light_pos[:] = base.light_pos + var.light_offset
    model.light_diffuse[:] = np.clip(base.light_diffuse * var.light_scale[:, None], 0.0, 1.0)
    model.cam_pos[:] = base.cam_pos + var.camera_offset
    for i in range(model.ncam):
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, _rotvec_quat(var.camera_rotvec[i]), base.cam_quat[i])
        model.cam_quat[i] = quat


# ----- views: the ego camera drawn from ranges, and poses between the scene's cameras ---------

EGO_BASE_AZIMUTH = 180.0
"""World yaw (degrees) from the looked-at point to the head at azimuth 0: the person stands on
the counter's -x side, as the base ``ego`` camera does (CAMERAS)."""


@dataclass(frozen=True)
class ViewRange:
    """Ranges an ego view is drawn from; each is (low, high), and a ``symmetric`` one is drawn
    as a magnitude in it with a random sign (so a held-out range can surround train's)."""

    distance: tuple[float, float]
    """Metres from the head to the looked-at point (the hand and the passive object)."""
    azimuth: tuple[float, float]
    """Degrees about the vertical, from the person's facing direction."""
    elevation: tuple[float, float]
    """Degrees of the head above the looked-at point's horizontal plane."""
    roll: tuple[float, float]
    """Degrees the head tilts about its viewing axis."""
    sway: tuple[float, float] = (0.0, 2.5)
    """Head motion during the clip: amplitude (degrees) of its azimuth and elevation swing."""
    bob: tuple[float, float] = (0.0, 0.012)
    """Head motion during the clip: amplitude (m) of its up-down bob."""
    period: tuple[float, float] = (1.5, 4.0)
    """Seconds per cycle of the head's motion."""
    symmetric: tuple[str, ...] = ()
    """Fields drawn as +-magnitude (azimuth, roll), the rest as a plain uniform value."""


VIEW_RANGES: dict[str, ViewRange] = {
    "train": ViewRange(
        distance=(0.40, 0.60),
        azimuth=(-25.0, 25.0),
        elevation=(35.0, 58.0),
        roll=(-6.0, 6.0),
    ),
    "heldout": ViewRange(
        distance=(0.60, 0.72),
        azimuth=(25.0, 38.0),
        elevation=(58.0, 68.0),
        roll=(6.0, 10.0),
        symmetric=("azimuth", "roll"),
    ),
}
"""Ego view ranges. ``heldout`` shares no distance, azimuth, elevation or roll with ``train``
(it lies just beyond each of train's edges: farther, more to the side, higher, more tilted), so
a held-out-view split shows head poses training never sees; head motion is drawn alike."""

HELDOUT_EGO = "ego-heldout"
"""The view name of the ego camera drawn from VIEW_RANGES['heldout'] (the same episode)."""


@dataclass(frozen=True)
class CameraPose:
    """A camera in the world: position, axes as the columns of ``xmat`` (x right, y up, looking
    along -z, MuJoCo's convention) and vertical field of view (degrees)."""

    pos: np.ndarray
    xmat: np.ndarray
    fovy: float

    @classmethod
    def look_at(cls, pos: np.ndarray, target: np.ndarray, roll: float, fovy: float) -> CameraPose:
        """A camera at ``pos`` looking at ``target``, rolled by ``roll`` degrees."""
        x, y = look_at_xyaxes(tuple(pos), tuple(target)).reshape(2, 3)
        c, s = np.cos(np.radians(roll)), np.sin(np.radians(roll))
        x, y = c * x + s * y, -s * x + c * y
        return cls(np.asarray(pos, float), np.stack([x, y, np.cross(x, y)], axis=1), float(fovy))

    @property
    def forward(self) -> np.ndarray:
        return -self.xmat[:, 2]

    def project(self, point: np.ndarray, height: int) -> tuple[float, float, float]:
        """Where world ``point`` lands in a square frame ``height`` pixels high: (column, row)
        from the top-left corner and its depth along the view (m; <= 0 behind the camera)."""
        rel = self.xmat.T @ (np.asarray(point, float) - self.pos)
        depth = float(-rel[2])
        if depth <= 0.0:
            return float("nan"), float("nan"), depth
        focal = self._focal(height)
        return (
            0.5 * height + focal * float(rel[0]) / depth,
            0.5 * height - focal * float(rel[1]) / depth,
            depth,
        )

    def pixels_per_metre(self, point: np.ndarray, height: int) -> float:
        """How many pixels a metre across the view spans at ``point``'s depth."""
        depth = self.project(point, height)[2]
        return self._focal(height) / depth if depth > 0.0 else 0.0

    def sees(self, centres: np.ndarray, radii: np.ndarray, aspect: float = 1.0) -> np.ndarray:
        """Which spheres (``centres`` (N, 3), ``radii`` (N,)) may show in this camera's frame
        (``aspect`` = width / height): False only for a sphere wholly behind the camera or
        wholly beyond one side of its view frustum, so leaving those out changes no pixel."""
        rel = (np.asarray(centres, float) - self.pos) @ self.xmat
        depth = -rel[:, 2]
        half_y = float(np.tan(np.radians(self.fovy) / 2))
        out = depth < -radii
        for half, across in ((half_y * aspect, rel[:, 0]), (half_y, rel[:, 1])):
            out |= (np.abs(across) - half * depth) / np.sqrt(1.0 + half * half) > radii
        return ~out

    def _focal(self, height: int) -> float:
        """The focal length in pixels of a frame ``height`` pixels high."""
        return 0.5 * height / float(np.tan(np.radians(self.fovy) / 2))

    @property
    def up(self) -> np.ndarray:
        return self.xmat[:, 1]


def _mat_quat(xmat: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(xmat, float).reshape(9))
    return quat


def blend_poses(a: CameraPose, b: CameraPose, t: float) -> CameraPose:
    """The pose ``t`` of the way from ``a`` to ``b``: position and field of view linearly,
    orientation along the shortest rotation (slerp)."""
    qa, qb = _mat_quat(a.xmat), _mat_quat(b.xmat)
    if qa @ qb < 0:
        qb = -qb
    angle = float(np.arccos(np.clip(qa @ qb, -1.0, 1.0)))
    if angle < 1e-9:
        q = qa
    else:
        q = (np.sin((1 - t) * angle) * qa + np.sin(t * angle) * qb) / np.sin(angle)
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, q / np.linalg.norm(q))
    return CameraPose((1 - t) * a.pos + t * b.pos, mat.reshape(3, 3), (1 - t) * a.fovy + t * b.fovy)


@dataclass(frozen=True)
class EgoView:
    """One episode's head camera: where it is around the looked-at point and how it moves."""

    distance: float
    azimuth: float
    elevation: float
    roll: float
    sway: float
    bob: float
    period: float
    phase: tuple[float, float, float]
    fovy: float = EGO_FOVY

    def pose(self, target: np.ndarray, t: float) -> CameraPose:
        """The camera at ``t`` seconds into the clip, looking at ``target`` (the gaze stays on
        the work while the head swings and bobs)."""
        w = 2 * np.pi * t / self.period
        az = np.radians(EGO_BASE_AZIMUTH + self.azimuth + self.sway * np.sin(w + self.phase[0]))
        el = np.radians(self.elevation + self.sway * np.sin(w + self.phase[1]))
        back = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        pos = np.asarray(target, float) + self.distance * back
        pos = pos + np.array([0.0, 0.0, self.bob * np.sin(w + self.phase[2])])
        return CameraPose.look_at(pos, target, self.roll, self.fovy)


def draw_ego_view(rng: np.random.Generator, views: str = "train") -> EgoView:
    """An ego view from VIEW_RANGES[views]; uses only ``rng``."""
    if views not in VIEW_RANGES:
        raise ValueError(f"views must be one of {', '.join(VIEW_RANGES)}; got {views!r}")
    spec = VIEW_RANGES[views]

    def draw(name: str) -> float:
        lo, hi = getattr(spec, name)
        value = float(rng.uniform(lo, hi))
        if name in spec.symmetric:
            value *= float(rng.choice((-1.0, 1.0)))
        return value

    values = {n: draw(n) for n in ("distance", "azimuth", "elevation", "roll", "sway", "bob")}
    period = float(rng.uniform(*spec.period))
    phase = tuple(float(p) for p in rng.uniform(0.0, 2 * np.pi, 3))
    return EgoView(**values, period=period, phase=phase)  # type: ignore[arg-type]


def in_range(view: EgoView, views: str) -> bool:
    """Whether ``view``'s distance and angles lie in VIEW_RANGES[views]."""
    spec = VIEW_RANGES[views]
    for name in ("distance", "azimuth", "elevation", "roll"):
        lo, hi = getattr(spec, name)
        value = getattr(view, name)
        value = abs(value) if name in spec.symmetric else value
        if not lo <= value <= hi:
            return False
    return True


@dataclass(frozen=True)
class ViewSpec:
    """A view to render: a scene camera, the held-out-range ego, or a pose ``fraction`` of the
    way from camera ``first`` to camera ``second`` (named ``first-second-PERCENT``)."""

    name: str
    first: str
    second: str | None = None
    fraction: float = 0.0


BASE_VIEWS: tuple[str, ...] = (*CAMERA_NAMES, HELDOUT_EGO)
"""Views with a pose of their own; a blend names two of them and a percentage."""


def parse_view(name: str) -> ViewSpec:
    """``ego``, ``third``, ``top``, ``ego-heldout``, or ``A-B-P``: the pose P% of the way from
    view A to view B (e.g. ``ego-third-50``); ValueError saying what is allowed otherwise."""
    if name in BASE_VIEWS:
        return ViewSpec(name, name)
    for first in BASE_VIEWS:
        for second in BASE_VIEWS:
            prefix = f"{first}-{second}-"
            if first != second and name.startswith(prefix) and name[len(prefix) :].isdigit():
                percent = int(name[len(prefix) :])
                if 1 <= percent <= 99 and name[len(prefix)] != "0":
                    return ViewSpec(name, first, second, percent / 100.0)
    raise ValueError(
        f"camera must be one of {', '.join(BASE_VIEWS)} or A-B-P (the pose P% of the way from "
        f"view A to view B, P in 1..99, e.g. ego-third-50); got {name!r}"
    )
