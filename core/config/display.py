"""How the workbench draws the surfaces (no effect on the engine's numbers)."""

from __future__ import annotations

from typing import Literal

from ._fields import Section, param


class DisplayParams(Section):
    """Radii at which the spherical surfaces are drawn, and drawing styles."""

    raw_surface_radius_m: float = param(9.0, gt=0.0, le=100.0, step=0.5, unit="m", ros1="org_oc_srfc_rds_viz",
                                        help="Radius at which the occupancy surface S_g is drawn.")
    mean_surface_radius_m: float = param(8.0, gt=0.0, le=100.0, step=0.5, unit="m", ros1="gp_oc_srfc_rds_viz",
                                         help="Radius at which the predicted surface S_mu_g is drawn.")
    variance_surface_radius_m: float = param(8.0, gt=0.0, le=100.0, step=0.5, unit="m", ros1="gp_nav_var_viz",
                                             help="Radius at which the variance surface S_sigma_g is drawn.")
    gradient_radius_m: float = param(8.0, gt=0.0, le=100.0, step=0.5, unit="m", ros1="grad_rds_viz",
                                     help="Radius of the reference's gradient view (carried for export).")
    nav_surface_radius_m: float = param(8.0, gt=0.0, le=100.0, step=0.5, unit="m", ros1="nav_gp_rds_viz",
                                        help="Radius at which the N-SGP grid is drawn.")
    surface_style: Literal["points", "mesh"] = param("points", help="Draw surfaces as point clouds or meshes.")
    point_size: float = param(0.05, gt=0.0, le=1.0, step=0.01, unit="m", help="Point size in the 3D scene.")
