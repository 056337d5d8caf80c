# The paper's cell with the camera's orientation searched as well as its position.
#
# The paper fixes the camera looking straight down and names orientation search as its future
# work. Here every node of the paper's grid (18 mm, the ideal space of section 5.5) may take four
# orientations: down (the paper's), tilted 10 and 20 degrees towards the marker, and looking at
# it. A pose is a node where the arm reaches it inside Table A2's limits and the marker images at
# least marker_margin_px inside the frame in both eyes (docs/poses.md); looking down, the marker
# images 0.3-57 px from the frame's edge.
#
# marker_margin_px: about twice the imaged radius of the marker's 40 mm ring (9 px at the 2.2 m
# median range, 1080p), so the whole ring is in the frame. angle_weight: w of the pose distance, from `etsearch bench views paper_pose`: a turn of
# up to 41 degrees changes the marker's precision at a position by no more than 4 %, what one or
# two 18 mm steps along the range do, so w = 0.05 m/rad (docs/poses.md).
#
# The objective is the marker's precision: at each node the camera triangulates the marker from
# noise.precision_repeats independent captures, and N = (precision / precision_target_m)^2 frames
# would reach the target. The energy, noise field and policy are the paper's (paper.yaml).
# `etsearch compare-orientations paper_pose` runs the same seeds with `down` alone.
name: paper_pose
description: >-
  The paper's IRB 4600 cell with the camera's orientation searched: down, tilt 10, tilt 20 and
  look-at poses at every node, the marker's precision as the objective.
seed: 0
backend: mujoco
robot:
  model: irb4600
  camera: zed2
  resolution: [1920, 1080]
space:
  chain: paper
  L_M: 2.83
  L_VT: null
  grid_resolution: 0.018
  marker_diameter: 0.012
  min_marker_pixels: 5
  orientations: [down, tilt_10, tilt_20, look_at]
  marker_margin_px: 20
  angle_weight: 0.05
energy:
  e_bound: 1.0e4
  e_threshold: 3.0e3
  tau_in: 0.01
  reference: smooth
  motor_model: physical
  gravity: full
  speed_limit: time_scale
  motors:
    preset: irb4600
noise:
  sigma_target: 1.0
  objective: precision
  precision_target_m: 0.002
  field:
    kind: gaussians
    base: 8.0
    terms:
      - {center: [1.35, 0.15, 1.70], amplitude: -5.0, width: 0.08}   # global minimum, sigma 3
      - {center: [1.58, -0.12, 1.45], amplitude: -3.5, width: 0.08}  # local minimum, sigma 4.5
policy:
  name: paper
  k_est: 5.0
  k_sd: 50.0
  evaluation: expected
