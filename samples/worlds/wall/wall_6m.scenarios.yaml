# The wall worlds' scenarios (core/sim/gazebo reads NAME.scenarios.yaml beside NAME.world; they
# replace the base world's). Written by samples/make_wall_worlds.py. Units: m, rad.
scenarios:
  straight:
    start: {x_m: -12, y_m: 0, yaw_rad: 0.0000000}
    goal: {x_m: 8, y_m: 0}
    note: "start on the straight line, facing the goal 8 m behind the wall"
  offset_1m:
    start: {x_m: -12, y_m: 1, yaw_rad: -0.0499584}
    goal: {x_m: 8, y_m: 0}
    note: "start 1 m to the line's left, facing the goal 8 m behind the wall"
  offset_2m:
    start: {x_m: -12, y_m: 2, yaw_rad: -0.0996687}
    goal: {x_m: 8, y_m: 0}
    note: "start 2 m to the line's left, facing the goal 8 m behind the wall"
  offset_3m:
    start: {x_m: -12, y_m: 3, yaw_rad: -0.1488899}
    goal: {x_m: 8, y_m: 0}
    note: "start 3 m to the line's left, facing the goal 8 m behind the wall"
