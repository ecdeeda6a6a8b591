"""Keys of the reference ROS 1 node's parameter file that the workbench carries but does not use.

They exist so that a robot's `vg_nav.yaml` imports without error and exports back unchanged: frame names,
debug switches and the goal-frame flags of the reference node (defaults as in its vg_nav.yaml).
"""

from __future__ import annotations

from pydantic import field_validator

from ._fields import Section, param

_UNUSED = "carried to the robot unchanged; the workbench does not use it"


class RosNodeParams(Section):
    """The reference node's remaining parameters, passed through to exports."""

    pcl_skip: int = param(3, ge=1, le=100, step=1, ros1="pcl_skp",
                          help="LiDAR azimuth down-sampling the node reads (pcl_skp) but never applies (its "
                               f"downsample_pcl is not called; geometry.azimuth_stride is ours); {_UNUSED}.")
    observation_rate_hz: float = param(0.0, ge=0.0, le=1000.0, step=0.5, unit="Hz", ros1="proj_lfrq",
                                       help=f"Optional slow-down of the observation rate (proj_lfrq); {_UNUSED}.")
    lidar_frame: str = param("velodyne", ros1="velodyne_frame", help=f"LiDAR tf frame (velodyne_frame); {_UNUSED}.")
    scan_frame: str = param("velodyne", ros1="scan_frame", help=f"Scan tf frame (scan_frame); {_UNUSED}.")
    log_data: bool = param(False, ros1="log_data", help=f"Log timings and odometry to files (log_data); {_UNUSED}.")
    simulation: bool = param(False, ros1="sim", help=f"The node runs in simulation (sim); {_UNUSED}.")
    variance_image_debug: bool = param(False, ros1="gp_nav_var_img_viz",
                                       help=f"Debug image of the variance surface (gp_nav_var_img_viz); {_UNUSED}.")
    augment_data: bool = param(False, ros1="gp_nav_aug_data",
                               help=f"Augment the GP data to make it periodic (gp_nav_aug_data); {_UNUSED}.")
    goal_in_robot_frame: bool = param(False, ros1="gp_nav_lcl",
                                      help=f"Goal given in the robot frame (gp_nav_lcl); {_UNUSED}.")
    goal_in_world_frame: bool = param(True, ros1="gp_nav_glbl",
                                      help=f"Goal given in the world frame (gp_nav_glbl); {_UNUSED}.")

    @field_validator("lidar_frame", "scan_frame")
    @classmethod
    def _frame_name(cls, value: str) -> str:
        if not value or value != value.strip() or any(ch.isspace() for ch in value):
            raise ValueError(f"a tf frame name must be non-empty without spaces, not {value!r}")
        return value
