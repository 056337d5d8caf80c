# The paper's setup (section 5 and 6 of Li and Assadian): the default scenario.
#
# Space: the printed numeric chain (r_V = 1.716 m, r_T = 1.606 m, tan(alpha/2) = 0.934), the
# marker at L_M = 2.83 m (eq. 74) and the arms at the smallest interference-free distance
# L_VT = r_Vr + r_Tr = 4.182 m (eq. 60). The paper does not print its grid spacing; 18 mm is the
# coarsest whole-millimetre spacing that gives more than 2 000 realistic nodes (2 281 ideal,
# 2 185 realistic), and it agrees with the 0.04-0.13 m Avg_Dis_new of Tables 2-3 (2 to 7 steps).
#
# Energy, noise and policy: section 6's K_est = 5 and K_sd = 50 1/m. The paper's E_bound = 12 ws
# and E_T are in its own energy units (erratum 15); here they are joules of the realistic
# irb4600 drive train (E_bound = 1e4 J, E_T = 3e3 J, as in paper_fig22.yaml; docs/search.md).
# The noise field has two wells, the deeper one the global minimum.
#
# Backend: the whole loop. Every move is simulated in MuJoCo, every measurement renders the
# Zed 2's left eye under the cell's lights, adds the field's noise, and estimates sigma from that
# one frame (liu2013); N comes from the estimate. `--backend analytic` gives the fast surrogate.
name: paper
description: >-
  ABB IRB 4600 camera arm with a Zed 2 watching a marker at L_M = 2.83 m; the operational space,
  grid and parameters of the paper.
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
