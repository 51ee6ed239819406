"""Sensor-and-grasp profiles: how the simulated Myrmex pads read and how a handover sits.

- ``ideal``: the original model (rigid engagement band, linear read-out, shear crosstalk that
  rises at table contact, the object exactly as commanded in the hand).
- ``realistic``: calibrated to the real pads' image statistics (``placing-bt calibrate``):
  a Winkler foam layer, misaligned pad faces, handover offsets and tilts drawn per grasp, a
  voltage-divider read-out, per-taxel gains, hot and dead rim taxels, creep, and a table
  contact that unloads the foam. Every mechanism, value and source is in docs/SENSOR_MODEL.md.

A profile is chosen per run: the ``sensor`` port of ``SimHandover`` (the place trees declare it
as a root port, so ``placing-bt run ... --set sensor=ideal``), ``placing-bt collect --sensor``,
``placing-bt evaluate --sensor``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from placing_bt.backends import DEFAULT_SENSOR_PROFILE
from sim_world.myrmex import MyrmexConfig

DEFAULT_PROFILE = DEFAULT_SENSOR_PROFILE  # declared once, in placing_bt.backends


@dataclass(frozen=True)
class GraspVariation:
    """How a person's handover departs from the commanded one (drawn per grasp, seeded)."""

    offset_range: tuple[float, float] = (0.0, 0.0)  # m added to the default offset, uniform
    tilt_sd: float = 0.0  # rad, about the approach axis and the pad's across axis each

    @property
    def varies(self) -> bool:
        return self.tilt_sd > 0.0 or self.offset_range != (0.0, 0.0)


@dataclass(frozen=True)
class SensorProfile:
    name: str
    myrmex: MyrmexConfig
    grasp: GraspVariation = field(default_factory=GraspVariation)
    summary: str = ""


REALISTIC_MYRMEX = MyrmexConfig(
    contact_model="winkler",
    foam_modulus=2.0e5,  # Pa: soft conductive PU foam, 0.1-1 MPa
    foam_thickness=0.003,  # m
    toe_mean=0.017,  # rad (1.0 deg): the fingers bend open under the grip load
    toe_sd=0.009,  # rad (0.5 deg) per grasp and pad
    roll_sd=0.009,  # rad (0.5 deg)
    shear_crosstalk=0.0,  # the rigid model's unsigned crosstalk is replaced by:
    axial_shear_coupling=0.6,  # N per N of traction along the pad's long axis
    response_force=1.8,  # N, f0 of f / (f + f0)
    saturation_force=1.0,
    gain_sd=0.15,
    hot_border=2,
    hot_level=(0.1, 0.3),
    dead_border=1,
    creep=0.02,  # about 12 % in 60 s
    creep_tau=0.1,
)

PROFILES: dict[str, SensorProfile] = {
    "realistic": SensorProfile(
        name="realistic", myrmex=REALISTIC_MYRMEX,
        grasp=GraspVariation(offset_range=(-0.01, 0.04), tilt_sd=0.035),
        summary="calibrated to the real pads' images (docs/SENSOR_MODEL.md)"),
    "ideal": SensorProfile(
        name="ideal", myrmex=MyrmexConfig(),
        summary="the idealised model: full-pad bands, no misalignment, rises at contact"),
}


class UnknownProfile(ValueError):
    """A sensor profile name that is not defined."""


def sensor_profile(name: str) -> SensorProfile:
    """The profile called ``name``; UnknownProfile lists the allowed ones."""
    if name not in PROFILES:
        raise UnknownProfile(f"unknown sensor profile '{name}'; allowed: "
                             f"{', '.join(PROFILES)}")
    return PROFILES[name]
