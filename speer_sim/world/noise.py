"""Noise model of the simulated world: 1-sigma values per source, with hardware floors.

The floors are what real hardware gives at best (issue 4; IMU values from the LSM6DSOX datasheet:
accelerometer noise density 70 ug/sqrt(Hz), zero-g offset 20 mg typical; gyroscope noise density
3.8 mdps/sqrt(Hz), zero-rate level 1 dps typical). A scenario may raise any value, never lower it:
a lower value is rejected at load with the field and the floor.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from speer_common.validation import FieldError, number

FLOORS: dict[str, float] = {
    "spring_efficiency_rel": 0.03,
    "range_m": 0.1,
    "elevation_deg": 0.2,
    "release_timing_s": 0.005,
    "wheel_slip_rel": 0.02,
    "accel_noise_density_ug_rthz": 70.0,
    "accel_bias_mg": 20.0,
    "gyro_noise_density_mdps_rthz": 3.8,
    "gyro_bias_dps": 1.0,
    "launch_angle_deg": 0.0,
    "cone_phase_deg": 0.0,
    # closed loop (issue 8): muzzle light gates and the gyro after its bias calibration
    "gate_timestamp_jitter_s": 20.0e-6,  # one GPIO edge's kernel timestamp (HARDWARE.md, UNCONFIRMED)
    "gate_spacing_m": 1.0e-4,  # the gates' spacing as measured (calipers), 1 sigma
    "gyro_bias_drift_dps": 0.05,  # zero-rate level change after calibration (~0.01 dps/degC x 5 degC, UNCONFIRMED)
}


@dataclass(frozen=True)
class NoiseModel:
    spring_efficiency_rel: float = FLOORS["spring_efficiency_rel"]
    range_m: float = FLOORS["range_m"]
    elevation_deg: float = FLOORS["elevation_deg"]
    release_timing_s: float = FLOORS["release_timing_s"]
    wheel_slip_rel: float = FLOORS["wheel_slip_rel"]
    accel_noise_density_ug_rthz: float = FLOORS["accel_noise_density_ug_rthz"]
    accel_bias_mg: float = FLOORS["accel_bias_mg"]
    gyro_noise_density_mdps_rthz: float = FLOORS["gyro_noise_density_mdps_rthz"]
    gyro_bias_dps: float = FLOORS["gyro_bias_dps"]
    launch_angle_deg: float = 0.1  # elevation servo repeatability (floor 0: UNCONFIRMED spec)
    cone_phase_deg: float = 0.0  # loading roll error
    gate_timestamp_jitter_s: float = FLOORS["gate_timestamp_jitter_s"]
    gate_spacing_m: float = FLOORS["gate_spacing_m"]
    gyro_bias_drift_dps: float = FLOORS["gyro_bias_drift_dps"]

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            fv = number(f"noise.{f.name}", v)
            floor = FLOORS[f.name]
            if fv < floor:
                raise FieldError(
                    f"noise.{f.name}",
                    f"{v} is below the hardware floor {floor} (a scenario may raise noise, never lower it)"
                )

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None) -> NoiseModel:
        data = dict(data or {})
        known = {f.name for f in fields(cls)}
        for k in data:
            if k not in known:
                raise FieldError(f"noise.{k}", f"unknown noise field (known: {', '.join(sorted(known))})")
        return cls(**{k: number(f"noise.{k}", v) for k, v in data.items()})
