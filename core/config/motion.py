"""Motion command (paper II-C): v = k_a rho* - k_b |a*|, w = k_c a*, clipped to the robot's limits.

The reference's controller (the diff_drive package) writes v = KP d, w = KA a + KB b, where d and a are the
distance and bearing of the sub-goal and b the error to its final heading. So k_a is KP and k_c is KA; the
paper's k_b (slow down while turning) has no reference key; KB is kept as `k_heading` for the export only,
since the paper's law has no final-heading term.
"""

from __future__ import annotations

from ._fields import Section, param


class MotionParams(Section):
    """From the selected LNP (rho*, a*) to (v, w)."""

    k_a: float = param(0.2, ge=0.0, le=10.0, step=0.01, unit="1/s", ros1="KP",
                       help="k_a, linear gain: v = k_a rho* - k_b |a*| (the reference's KP).")
    k_b: float = param(0.0, ge=0.0, le=10.0, step=0.01, unit="m/(s rad)",
                       help="k_b, slow-down while turning: v = k_a rho* - k_b |a*| (no reference key).")
    k_c: float = param(0.5, ge=0.0, le=10.0, step=0.01, unit="1/s", ros1="KA",
                       help="k_c, angular gain: w = k_c a* (the reference's KA).")
    k_heading: float = param(-0.1, ge=-10.0, le=10.0, step=0.01, unit="1/s", ros1="KB",
                             help="The reference controller's KB on the final-heading error; unused by the "
                                  "paper's law, kept so exports carry it.")
    turn_in_place_rad: float = param(
        3.1416, gt=0.0, le=3.1416, step=0.05, unit="rad",
        help="v = 0 while the target's bearing |a*| exceeds this: turn on the spot instead of driving an arc "
             "(ours; pi = never, the paper's law).")
    rate_hz: float = param(5.0, gt=0.0, le=100.0, step=1.0, unit="Hz", ros1="rate",
                           help="Rate of the reference's motion controller.")
    forward_only: bool = param(True, ros1="forwardMovementOnly",
                               help="Never command a negative linear speed.")
    max_linear_speed: float = param(0.8, ge=-10.0, le=10.0, step=0.05, unit="m/s", ros1="max_linear_speed",
                                    help="Upper limit of v (the real Jackal runs at 0.5 m/s, the sim at 1.0).")
    min_linear_speed: float = param(-0.8, ge=-10.0, le=10.0, step=0.05, unit="m/s", ros1="min_linear_speed",
                                    help="Lower limit of v.")
    max_angular_speed: float = param(1.0, ge=-20.0, le=20.0, step=0.05, unit="rad/s",
                                     ros1="max_angular_speed", help="Upper limit of w.")
    min_angular_speed: float = param(-1.0, ge=-20.0, le=20.0, step=0.05, unit="rad/s",
                                     ros1="min_angular_speed", help="Lower limit of w.")
    linear_tolerance: float = param(0.1, ge=0.0, le=10.0, step=0.01, unit="m", ros1="linear_tolerance",
                                    help="The controller stops within this distance of its sub-goal.")
    angular_tolerance: float = param(0.1, ge=0.0, le=3.2, step=0.01, unit="rad", ros1="angular_tolerance",
                                     help="Heading tolerance of the reference's controller.")
    max_linear_acceleration: float = param(0.1, gt=0.0, le=100.0, step=0.05, unit="m/s^2",
                                           ros1="max_linear_acceleration",
                                           help="Acceleration limit of the reference's controller.")
    max_angular_acceleration: float = param(0.1, gt=0.0, le=100.0, step=0.05, unit="rad/s^2",
                                            ros1="max_angular_acceleration",
                                            help="Angular acceleration limit of the reference's controller.")
