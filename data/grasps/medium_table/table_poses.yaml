seed: 0
settle:
  poses: 4
  drop_height: 0.2
  max_steps: 2400
  rest_steps: 30
  linear_tol: 0.002
  angular_tol: 0.02
  lateral_friction: 0.6
clearance: 0.005
margin: 0.0001
per_pose: 4
