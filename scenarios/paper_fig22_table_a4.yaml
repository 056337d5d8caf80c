# Figure 22 of the paper under the paper's own drive train (Table A4) and reference (the delayed
# step of eq. 45): the preset the paper's experiments are reproduced with. Everything else is
# paper_fig22.yaml. Table A4 is not physical (docs/energy.md): these joules are not a real arm's.
#
# Energy: the paper's E_bound = 12 ws and E_T = 0.5-3 ws are in the paper's own units
# (erratum 15). Here the physical motor model with Table A4 prices every move (full gravity,
# tau_delay = 0.2 s, time scaling at the speed limits). A move between neighbouring nodes costs
# 3e3-4e4 J, a move across the space about 1e6 J, and a move into the top band (Z >= 1.80 m),
# where Table A2's q5 <= 120 deg forces the flipped wrist, about 1.1e7 J: an energy barrier.
# The global minimum sits behind that barrier, the local one in the middle of the space.
# With E_bound = 2e7 J the three regimes of section 6 appear (20 seeds each, docs/search.md):
#   E_T = 0 J:          explores, finds the global minimum (90 %), cannot get back (15 % end there)
#   E_T = 0.4-15e6 J:   reaches the global minimum (90 %)
#   E_T >= 1.7e7 J:     conservative from the start, misses it (5-10 %)
# The default E_T = 6e6 J is mid-range.
name: paper_fig22_table_a4
description: >-
  Figure 22 under the paper's Table A4 motors and delayed-step reference (not physical; kept to
  reproduce the paper's experiments).
seed: 0
robot:
  model: irb4600
  camera: zed2
  resolution: [1920, 1080]
space:
  chain: paper
  L_M: 2.83
  grid_resolution: 0.018
  # the configuration rule these figures were measured with (the band's edge one layer lower,
  # at Z = 1.80 m; the default `continuous` moves it to 1.836 m, docs/search.md)
  configuration: paper
energy:
  e_bound: 2.0e7
  e_threshold: 6.0e6
  tau_in: 0.01
  tau_delay: 0.2
  reference: delayed_step
  motor_model: physical
  gravity: full
  speed_limit: time_scale
  accounting: paper  # the paper's: moves only, per axis, ideal gears
  motors:
    preset: table_a4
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
