# The policy benchmark suite (etsearch bench policies scenarios/policy_suite.yaml).
# Every scenario starts from paper_fig22.yaml (the paper's grid, the irb4600 drive train,
# E_bound = 1e4 J, E_T = 3e3 J, 2 % estimator noise) unless its set says otherwise, and changes
# the noise field; each also runs as a "_noisy" variant with 15 % estimator noise.
name: policy_suite
seeds: 20
policies: [paper, greedy, random, brute_force, gp_ei, safe_bo, paper_confirm]
noisy_variant:
  noise.estimator_noise: 0.15
# paper_fig22.yaml keeps the paper's return rule (below_threshold) for Figure 22; the benchmark
# runs every policy under the honest default: the way back is kept at every energy level.
set:
  policy.return_reserve: always
scenarios:
  # The paper's two-minimum field: the global minimum behind the wrist-flip barrier.
  - name: two_minimum
    scenario: paper_fig22.yaml
  # One narrow, deep well far from where the camera starts (start drawn near the top left).
  - name: narrow_far_well
    scenario: paper_fig22.yaml
    set:
      noise.field:
        kind: two_minimum
        base: 8.0
        global_center: [1.60, -0.15, 1.42]
        global_depth: 6.5
        global_width: 0.03
        local_center: [1.32, 0.12, 1.74]
        local_depth: 3.0
        local_width: 0.08
      policy.start.center: [1.32, 0.12, 1.74]
      policy.start.radius: 0.12
  # Three equal minima: any of them is the global minimum.
  - name: equal_minima
    scenario: paper_fig22.yaml
    set:
      noise.field:
        kind: gaussians
        base: 8.0
        terms:
          - {center: [1.30, 0.15, 1.75], amplitude: -5.0, width: 0.06}
          - {center: [1.58, -0.15, 1.45], amplitude: -5.0, width: 0.06}
          - {center: [1.44, 0.00, 1.62], amplitude: -5.0, width: 0.06}
  # A smooth bowl: one wide well in the middle of the space.
  - name: smooth_bowl
    scenario: paper_fig22.yaml
    set:
      noise.field:
        kind: gaussians
        base: 8.0
        terms:
          - {center: [1.44, 0.0, 1.62], amplitude: -6.0, width: 0.25}
