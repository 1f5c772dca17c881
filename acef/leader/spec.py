"""Leader arm description: geometry, inertia, limits, motor and friction, loaded from TOML.

A built arm differs from the default in lengths, masses and friction, so every number the
kinematics, dynamics, MJCF and motor conversions use lives in one file that a calibration can
rewrite; nothing is hard-coded in the code that consumes it.
"""

import dataclasses
import math
import tomllib
import typing
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any, Self

from acef.errors import InputError

Vec3 = tuple[float, float, float]

DEFAULT_SPEC_FILE = "default_leader.toml"


class LeaderSpecError(InputError):
    """A missing, unknown or invalid spec field; the message names it and lists the valid ones."""

    def __init__(self, problem: str, field: str, detail: str, valid: tuple[str, ...],
                 source: str = "") -> None:
        self.problem, self.field, self.detail, self.valid = problem, field, detail, valid
        where = f"{source}: " if source else ""
        why = f" ({detail})" if detail else ""
        section = field.rpartition(".")[0]
        scope = f" in [{section}]" if section else ""
        super().__init__(
            f"{where}{problem} field '{field}'{why}; valid fields{scope}: {', '.join(valid)}"
        )

    def within(self, prefix: str, source: str = "") -> "LeaderSpecError":
        """The same error, seen from the enclosing table (so the path names the TOML key)."""
        field = f"{prefix}.{self.field}" if prefix else self.field
        return LeaderSpecError(self.problem, field, self.detail, self.valid, source)


def _names(obj: Any) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(obj))


def _invalid(obj: Any, name: str, detail: str) -> LeaderSpecError:
    return LeaderSpecError("invalid", name, detail, _names(obj))


def _require(obj: Any, ok: bool, name: str, detail: str) -> None:
    if not ok:
        raise _invalid(obj, name, f"{detail}, got {getattr(obj, name)!r}")


@dataclasses.dataclass(frozen=True)
class GeometrySpec:
    """Link lengths (m) of the planar chain that the base yaw swings around."""

    base_height: float
    upper_arm: float
    forearm: float

    def __post_init__(self) -> None:
        for name in _names(self):
            _require(self, getattr(self, name) > 0.0, name, "must be > 0")


@dataclasses.dataclass(frozen=True)
class LinkSpec:
    """One rigid link: mass (kg), COM (m) and diagonal inertia about the COM (kg m²), link frame."""

    mass: float
    com: Vec3
    inertia: Vec3

    def __post_init__(self) -> None:
        _require(self, self.mass > 0.0, "mass", "must be > 0")
        a, b, c = self.inertia
        # MuJoCo rejects inertias that no mass distribution can produce.
        physical = min(a, b, c) > 0.0 and a + b >= c and b + c >= a and a + c >= b
        _require(self, physical, "inertia", "must be > 0 and satisfy the triangle inequality")


@dataclasses.dataclass(frozen=True)
class LinksSpec:
    """The three moving links, base (yaw) to forearm (handle)."""

    base: LinkSpec
    upper_arm: LinkSpec
    forearm: LinkSpec


@dataclasses.dataclass(frozen=True)
class JointsSpec:
    """Per-joint position limits (rad), q0 yaw, q1 shoulder, q2 elbow."""

    lower: Vec3
    upper: Vec3

    def __post_init__(self) -> None:
        ok = all(lo < hi for lo, hi in zip(self.lower, self.upper, strict=True))
        _require(self, ok, "upper", f"must exceed lower = {self.lower} joint by joint")


@dataclasses.dataclass(frozen=True)
class MotorSpec:
    """XM430-W350 drive: gearing, rotor inertia, torque limits and the current-torque model."""

    gear_ratio: float
    rotor_inertia: float
    stall_torque: float
    torque_limit: float
    torque_constant: float
    torque_offset: float
    torque_offset_blend: float

    def __post_init__(self) -> None:
        for name in ("gear_ratio", "rotor_inertia", "stall_torque", "torque_limit",
                     "torque_constant", "torque_offset_blend"):
            _require(self, getattr(self, name) > 0.0, name, "must be > 0")
        _require(self, self.torque_offset >= 0.0, "torque_offset", "must be >= 0")
        _require(self, self.torque_limit <= self.stall_torque, "torque_limit",
                 f"must not exceed stall_torque = {self.stall_torque}")

    @property
    def armature(self) -> float:
        """Rotor inertia seen at the joint (kg m²): it dominates the feel of a geared servo."""
        return self.rotor_inertia * self.gear_ratio**2


@dataclasses.dataclass(frozen=True)
class FrictionSpec:
    """Joint friction τ_f = coulomb·tanh(q̇/smoothing_velocity) + viscous·q̇ (per joint)."""

    coulomb: Vec3
    viscous: Vec3
    smoothing_velocity: float

    def __post_init__(self) -> None:
        _require(self, min(self.coulomb) >= 0.0, "coulomb", "must be >= 0")
        _require(self, min(self.viscous) >= 0.0, "viscous", "must be >= 0")
        _require(self, self.smoothing_velocity > 0.0, "smoothing_velocity", "must be > 0")


@dataclasses.dataclass(frozen=True)
class LeaderSpec:
    """Everything that describes one leader arm; see default_leader.toml for frames and units."""

    name: str
    geometry: GeometrySpec
    links: LinksSpec
    joints: JointsSpec
    motor: MotorSpec
    friction: FrictionSpec

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "") -> Self:
        """Build from parsed TOML; errors name the offending dotted key and its siblings."""
        try:
            return _build(cls, data)
        except LeaderSpecError as err:
            raise err.within("", source) from None


def _parse_value(kind: Any, value: Any, name: str, owner: type) -> Any:
    """Check one TOML value against its annotated type; raises naming the field."""
    valid = tuple(f.name for f in dataclasses.fields(owner))
    if dataclasses.is_dataclass(kind):
        if not isinstance(value, Mapping):
            raise LeaderSpecError("invalid", name, "must be a table", valid)
        try:
            return _build(kind, value)
        except LeaderSpecError as err:
            raise err.within(name) from None
    if kind is str:
        if not isinstance(value, str):
            raise LeaderSpecError("invalid", name, f"must be a string, got {value!r}", valid)
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, int | float) \
                or not math.isfinite(value):
            raise LeaderSpecError("invalid", name, f"must be a finite number, got {value!r}",
                                  valid)
        return float(value)
    # Vec3
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise LeaderSpecError("invalid", name, f"must be a list of 3 numbers, got {value!r}",
                              valid)
    return tuple(_parse_value(float, v, name, owner) for v in value)


def _build(cls: type, data: Mapping[str, Any]) -> Any:
    hints = typing.get_type_hints(cls)
    valid = tuple(f.name for f in dataclasses.fields(cls))
    for key in data:
        if key not in hints:
            raise LeaderSpecError("unknown", key, "", valid)
    values = {}
    for name in valid:
        if name not in data:
            raise LeaderSpecError("missing", name, "", valid)
        values[name] = _parse_value(hints[name], data[name], name, cls)
    return cls(**values)


def load_leader_spec(path: str | Path | None = None) -> LeaderSpec:
    """Load a leader spec from TOML; without a path, the packaged default arm."""
    if path is None:
        text = resources.files(__package__).joinpath(DEFAULT_SPEC_FILE).read_text("utf-8")
        source = DEFAULT_SPEC_FILE
    else:
        text = Path(path).read_text("utf-8")
        source = str(path)
    return LeaderSpec.from_dict(tomllib.loads(text), source)
