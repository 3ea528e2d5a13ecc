"""Chapter 7: the MuJoCo table-top scene and the data-set collection (7.1, 7.2).

Defaults are the thesis's values (configs/thesis.yaml); configs/demo.yaml shrinks them.
Where the thesis is silent (cylinder and sphere sizes, masses, frictions, timings) the
choice and its reason are in docs/tabletop.md.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from latentim.config.base import StrictModel

# The world's objects and apertures, in the order the data set indexes them
# (envs/tabletop/names.py gives them to the other stages).
OBJECTS: tuple[str, ...] = ("cup", "cylinder", "sphere")
APERTURES: tuple[str, ...] = ("closed", "half_open", "open")

# Named sizes of the cylinder and the sphere (the thesis gives only the cup's, 7.1.1):
# (low, high) in metres. Why each was chosen, before any result of it: docs/tabletop.md.
OBJECT_SETS: dict[str, dict[str, tuple[float, float]]] = {
    # the first guess: smaller than the cup, so that the cup stands out from the top
    "small": {
        "cylinder_radius": (0.025, 0.05),
        "cylinder_height": (0.08, 0.24),
        "sphere_radius": (0.03, 0.06),
    },
    # Section 9.4's "three types of objects look similar" from the top camera: footprint and
    # top up to the cup's (r 7.5 cm, h 15 cm), down to what the half-open hand can pinch
    "cup_sized": {
        "cylinder_radius": (0.03, 0.075),
        "cylinder_height": (0.12, 0.18),
        "sphere_radius": (0.03, 0.075),
    },
}
THESIS_OBJECT_SET = "cup_sized"


class Range(StrictModel):
    """A closed interval ``[low, high]`` sampled uniformly."""

    low: float
    high: float

    @model_validator(mode="after")
    def _ordered(self) -> Range:
        if not self.high >= self.low:
            raise ValueError(f"high ({self.high}) must be >= low ({self.low})")
        return self


def _set_range(name: str, field: str) -> Range:
    low, high = OBJECT_SETS[name][field]
    return Range(low=low, high=high)


class ObjectsConfig(StrictModel):
    """Section 7.1.1: the cup is the thesis's; cylinder and sphere sizes are our choice."""

    cup_radius: float = Field(0.075, gt=0, le=0.3, description="cup radius [m] (thesis: 7.5 cm)")
    cup_height: float = Field(0.15, gt=0, le=0.5, description="cup height [m] (thesis: 15 cm)")
    cup_handle_offset: float = Field(
        0.125, gt=0, le=0.5, description="handle distance from the cup's axis [m] (thesis: 12.5 cm)"
    )
    cup_handle_length: float = Field(
        0.10, gt=0, le=0.5, description="vertical length of the handle [m] (thesis: 10 cm)"
    )
    cup_mass: float = Field(0.30, gt=0, le=50, description="cup mass [kg] (a ceramic mug)")
    # None (the default): the size range of tabletop.object_set. Kept None in the dumped
    # config, so that a later --set tabletop.object_set=NAME still takes effect.
    cylinder_radius: Range | None = Field(
        None, description="cylinder radius [m]; default (null): tabletop.object_set's"
    )
    cylinder_height: Range | None = Field(
        None, description="cylinder height [m]; default (null): tabletop.object_set's"
    )
    sphere_radius: Range | None = Field(
        None, description="sphere radius [m]; default (null): tabletop.object_set's"
    )
    density: float = Field(
        500.0,
        gt=0,
        le=25_000,
        description="cylinder and sphere density [kg/m^3] (hard wood / plastic)",
    )
    friction: float = Field(0.8, gt=0, le=10, description="sliding friction of the objects")
    rolling_friction: float = Field(
        0.002, ge=0, le=1, description="rolling friction of the sphere [m], so a pushed ball stops"
    )
    torsional_friction: bool = Field(
        False,
        description="true: cup and cylinder get MuJoCo condim 4, so that their torsional "
        "friction (0.005 m) acts; false (today, the thesis config's): condim 3, none "
        "(docs/preregistration.md §2)",
    )

    @field_validator("cylinder_radius", "cylinder_height", "sphere_radius")
    @classmethod
    def _positive_size(cls, v: Range | None, info: ValidationInfo) -> Range | None:
        if v is None:  # the object set's
            return v
        top = 0.5 if info.field_name == "cylinder_height" else 0.3
        if not 0 < v.low <= v.high <= top:
            raise ValueError(f"[{v.low}, {v.high}] m must lie in (0, {top}] m")
        return v


class CameraConfig(StrictModel):
    """The Kinect-like depth camera above the table (7.2)."""

    height: float = Field(0.85, gt=0.3, le=5, description="camera height above the table [m]")
    fov_deg: float = Field(
        57.0, gt=1, lt=170, description="field of view of the square image [deg] (Kinect: 57)"
    )
    image_size: int = Field(
        128, ge=8, le=1024, description="depth image side [pixels] (thesis: 128)"
    )
    max_depth: float = Field(
        4.0, gt=0, le=100, description="depth written where a ray hits nothing [m] (Kinect range)"
    )


class PathConfig(StrictModel):
    """Section 7.1.2: the semicircular path of the hand."""

    r_path: Range = Field(
        default_factory=lambda: Range(low=0.26, high=0.31),
        description="radius of the semicircle [m] (thesis: [26, 31] cm)",
    )
    clearance: float = Field(
        0.045,
        gt=0,
        le=0.5,
        description="height of the hand's grasp centre above the table at the lowest point [m]",
    )
    duration: float = Field(2.0, gt=0, le=60, description="time to follow the path [s]")
    settle_time: float = Field(0.1, ge=0, le=10, description="time the object settles before [s]")
    settle_after: float = Field(
        0.0,
        ge=0,
        le=10,
        description="time the hand holds its last pose after the path before the final pose "
        "is read [s]; 0 (the thesis's, 7.2): read at the end of the path "
        "(docs/preregistration.md §3)",
    )
    reflex_pause: float = Field(
        0.3,
        ge=0,
        le=10,
        description="open, half-open: the hand stops this long while the fingers close",
    )
    ik_waypoints: int = Field(
        13,
        ge=3,
        le=1000,
        description="arm: IK solves along the path; joint targets interpolated between",
    )


class CollectionConfig(StrictModel):
    """Section 7.2: the data set."""

    n_per_combination: int = Field(
        5184, ge=1, le=1_000_000, description="interactions per (object, aperture) (thesis: 5184)"
    )
    chunk_size: int = Field(256, ge=1, le=100_000, description="interactions per Zarr chunk / job")
    n_jobs: int = Field(1, ge=-1024, le=1024, description="worker processes; <= 0 means all cores")


class TableTopConfig(StrictModel):
    """Chapter 7: the MuJoCo table-top scene and the data-set collection (7.1, 7.2)."""

    carrier: Literal["arm", "floating"] = Field(
        "arm",
        description="what moves the hand: the UR10 arm with IK (thesis), or the same hand on a "
        "mocap weld (faster; the demo's)",
    )
    object_set: str = Field(
        THESIS_OBJECT_SET,
        description="named cylinder and sphere sizes (OBJECT_SETS); a size range given in "
        "object_model overrides the set's",
    )
    objects: list[str] = Field(default_factory=lambda: list(OBJECTS))
    apertures: list[str] = Field(default_factory=lambda: list(APERTURES))
    timestep: float = Field(0.002, gt=0, le=0.01, description="physics timestep [s]")
    table_half_size: float = Field(
        0.5, gt=0.2, le=5, description="half side of the square table [m]"
    )
    rotation_reading: Literal["euler_zyx_yaw", "twist_z", "euler_xyz_gamma", "zero_for_sphere"] = (
        Field(
            "twist_z",
            description="how dphi_z is read from the first and last pose (7.1.3; "
            "envs/tabletop/rotation.py). twist_z, the turn about the world z axis of the "
            "relative rotation, is the preregistered thesis reading "
            "(docs/preregistration.md §1); euler_zyx_yaw was the default before 2026-12-18",
        )
    )
    lift_threshold: float = Field(
        0.05, gt=0, le=1, description="dz above which an interaction counts as a lift [m]"
    )
    object_model: ObjectsConfig = Field(default_factory=ObjectsConfig)
    camera: CameraConfig = Field(default_factory=CameraConfig)
    path: PathConfig = Field(default_factory=PathConfig)
    collection: CollectionConfig = Field(default_factory=CollectionConfig)

    @field_validator("object_set")
    @classmethod
    def _known_object_set(cls, v: str) -> str:
        if v not in OBJECT_SETS:
            raise ValueError(f"unknown object set; choose from {sorted(OBJECT_SETS)}")
        return v

    @field_validator("objects")
    @classmethod
    def _known_objects(cls, v: list[str]) -> list[str]:
        bad = [o for o in v if o not in OBJECTS]
        if bad or not v:
            raise ValueError(f"unknown object(s) {bad}; choose from {list(OBJECTS)}")
        return v

    @field_validator("apertures")
    @classmethod
    def _known_apertures(cls, v: list[str]) -> list[str]:
        bad = [a for a in v if a not in APERTURES]
        if bad or not v:
            raise ValueError(f"unknown aperture(s) {bad}; choose from {list(APERTURES)}")
        return v

    @model_validator(mode="after")
    def _path_in_thesis_range(self) -> TableTopConfig:
        r = self.path.r_path
        if r.low <= 0 or r.high > 0.6:
            raise ValueError(f"path.r_path = [{r.low}, {r.high}] m must lie in (0, 0.6] m")
        return self

    def resolved_object_model(self) -> ObjectsConfig:
        """``object_model`` with every size range given: its own, else the object set's."""
        sizes = {
            name: _set_range(self.object_set, name)
            for name in OBJECT_SETS[self.object_set]
            if getattr(self.object_model, name) is None
        }
        return self.object_model.model_copy(update=sizes)

    @property
    def n_combinations(self) -> int:
        return len(self.objects) * len(self.apertures)

    @property
    def n_interactions(self) -> int:
        return self.n_combinations * self.collection.n_per_combination
