"""The grass-mud simulator: sensors, robot and trials (used by `core.sim`, not by the engine)."""

from __future__ import annotations

from ._fields import Section, param


class SimParams(Section):
    """Simulated sensors and robot."""

    lidar_azimuth_step_deg: float = param(0.2, ge=0.05, le=5.0, step=0.05, unit="deg",
                                          help="Azimuth step of the simulated VLP-16 (1,800 columns at 0.2).")
    lidar_range_noise_m: float = param(0.01, ge=0.0, le=1.0, step=0.005, unit="m",
                                       help="Standard deviation of the simulated LiDAR range noise.")
    max_speed_mps: float = param(1.0, gt=0.0, le=5.0, step=0.1, unit="m/s",
                                 help="Speed limit of the simulated Jackal (the paper's simulation: 1.0).")
    climb_limit_deg: float = param(20.0, gt=0.0, le=90.0, step=1.0, unit="deg",
                                   help="The simulated robot cannot advance on ground steeper than this.")
