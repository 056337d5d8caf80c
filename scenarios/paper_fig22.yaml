# Figure 22 of the paper: a field with two minima (one global), K_est = 5, K_sd = 50 1/m.
#
# Energy: the paper's E_bound = 12 ws and E_T = 0.5-3 ws are in the paper's own units
# (erratum 15). Here the irb4600 drive train prices every move (physical motor model, smooth
# reference, full gravity) as a real cell draws it: a shared DC bus, gear losses, the drives'
# standby and brakes (180 W) and standing still after each move. A move between neighbouring
# nodes costs 67-109 J, a median move about 270 J. E_bound = 1e4 J was about 150 of the paper's
# 8 cm moves under the paper's accounting (energy.accounting: paper); it buys 34 moves of seed 0
# now. E_T = 3e3 J keeps its 30 %. The global minimum lies in the top band (Z >= 1.836 m), where
# Table A2's q5 <= 120 deg leaves only the flipped wrist, so moves across the band's edge turn
# the wrist over (11 of 34 moves and 67 % of the energy of seed 0). Over 20 seeds
# (docs/search.md):
#   E_T = 0 J:           explores to the end of the budget, never ends at the global minimum
#   E_T = 200-500 J:     40-55 % reach it
#   E_T >= 3000 J:       95 % reach it; no conservative regime (that one is Table A4's,
#                        paper_fig22_table_a4.yaml)
name: paper_fig22
description: >-
  The paper's search experiment (Figure 22): the camera arm explores the operational space of
  paper.yaml over a two-minimum noise field with a limited motor-energy budget.
seed: 0
robot:
  model: irb4600
  camera: zed2
  resolution: [1920, 1080]
space:
  chain: paper
  L_M: 2.83
  grid_resolution: 0.018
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
  estimator_noise: 0.02
  global_min_tolerance: 0.05
  field:
    kind: two_minimum
    base: 8.0
    global_center: [1.21, 0.09, 1.845]
    global_depth: 6.0
    global_width: 0.06
    local_center: [1.44, -0.10, 1.60]
    local_depth: 4.5
    local_width: 0.08
    jitter: 0.0
policy:
  name: paper
  k_est: 5.0
  k_sd: 50.0
  evaluation: expected
  # The paper's return rule (eqs. 10-13): the reserve only at or below E_T. Figure 22's E_T
  # regimes exist only under it; the default, always, keeps the way back at every level.
  return_reserve: below_threshold
  # The paper's stop rule, also the default: spend until nothing is affordable
  # (policy.frame_value_J stops once no move is expected to save frames worth its energy).
  frame_value_J: null
  # A revisit keeps its first measurement, the rule Figure 22 and Tables 2-3 were measured
  # with here (the default, remeasure: true, measures again and combines).
  remeasure: false
