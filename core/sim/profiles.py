"""Sensor profiles: named sets of simulator sensor settings, applied over a config (`vgnav sim --sensors NAME`).

`ours` is the config's defaults. `reference_gazebo` is the reference repository's simulated Jackal
(`robot_sensors` in ../shared/worlds/grass_mud/gazebo/reference_worlds.json): the VLP-16 Gazebo ray sensor
with the macro's defaults (1,000 samples a turn, 0.4-6.0 m, noise 0.008 m) and the depth camera's 640 x 480
image with an 87 x 58 deg field of view whose point cloud stops at 8 m (and starts at 0.105 m).
Not modelled: the LiDAR's 0.4 m minimum range and the sensors' own rates (20 Hz, 30 Hz): the simulator
renders both at the planning rate.
"""

from __future__ import annotations

import math
from typing import Any

from ..errors import ConfigError

SENSOR_PROFILES: dict[str, dict[str, Any]] = {
    "ours": {},
    "reference_gazebo": {
        "sim.lidar_azimuth_step_deg": 0.36,                        # 1,000 samples a revolution
        "sim.lidar_max_range_m": 6.0,
        "sim.lidar_range_noise_m": 0.008,
        "sim.camera_width_px": 640,
        "sim.camera_height_px": 480,
        "sim.camera_hfov_deg": round(math.degrees(1.5184351666666667), 6),   # 87 deg
        "sim.camera_vfov_deg": round(math.degrees(1.0122901111111111), 6),   # 58 deg
        "sim.camera_depth_min_m": 0.105,
        "sim.camera_depth_max_m": 8.0,
    },
}


def sensor_profile(name: str) -> dict[str, Any]:
    """The config changes (dotted path -> value) of a sensor profile; ConfigError naming the known ones."""
    if name not in SENSOR_PROFILES:
        raise ConfigError(f"unknown sensor profile {name!r} (known: {', '.join(SENSOR_PROFILES)})")
    return dict(SENSOR_PROFILES[name])
