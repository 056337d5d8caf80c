# The tight policy suite (etsearch bench policies scenarios/policy_suite_tight.yaml): budgets
# that bind. Every scenario runs on paper_fig22.yaml's grid (18 mm, 2 185 realistic nodes) with
# the irb4600 drive train, under the default return rule (the way back is kept at every energy
# level), and also as a "_noisy" variant with 15 % estimator noise. A move between neighbouring
# nodes costs 67-109 J (median 86 J), the cheapest multi-hop path reaches every node within
# about 800 J, and the final node's frames are paid from the same budget, so these budgets
# (600-700 J) buy a handful of moves: brute force covers well under a quarter of
# the nodes, and the oracle (the lowest true N reachable within the budget) lies above the
# global minimum in most starts (docs/policies.md gives the counts). The four scenarios after
# the first start near the bottom of the space (policy.start) and keep their deepest point in
# the top band behind the wrist-flip barrier (z >= 1.818 m), a long way round. The fields'
# centres are realistic nodes, drawn once with numpy.random.default_rng(7) and written out;
# coordinates in [m].
name: policy_suite_tight
seeds: 20
policies: [paper, greedy, random, brute_force, gp_ei, safe_bo, paper_adaptive, paper_confirm]
set:
  policy.return_reserve: always
noisy_variant:
  noise.estimator_noise: 0.15
scenarios:
  # The paper's two-minimum field: the global minimum behind the wrist-flip barrier.
  - name: two_minimum_tight
    scenario: paper_fig22.yaml
    set:
      energy.e_bound: 600
      energy.e_threshold: 180
  # A deep, narrow well in the top band's far corner and a shallow, wide one halfway.
  - name: beyond_reach
    scenario: paper_fig22.yaml
    set:
      energy.e_bound: 700
      energy.e_threshold: 210
      policy.start.center: [1.60, 0.0, 1.35]
      policy.start.radius: 0.12
      noise.field:
        kind: gaussians
        base: 8.0
        terms:
          - {center: [1.170, 0.162, 1.872], amplitude: -6.50, width: 0.040}
          - {center: [1.422, 0.054, 1.620], amplitude: -3.00, width: 0.100}
  # Thirty shallow wells (amplitude -0.6 to -2.0, width 3-6 cm) at random nodes, the deepest
  # (-2.5) in the top band.
  - name: shallow_wells
    scenario: paper_fig22.yaml
    set:
      energy.e_bound: 700
      energy.e_threshold: 210
      policy.start.center: [1.60, 0.0, 1.35]
      policy.start.radius: 0.12
      noise.field:
        kind: gaussians
        base: 8.0
        terms:
          - {center: [1.206, 0.108, 1.836], amplitude: -1.86, width: 0.053}
          - {center: [1.314, -0.018, 1.692], amplitude: -0.92, width: 0.039}
          - {center: [1.458, 0.054, 1.548], amplitude: -0.61, width: 0.055}
          - {center: [1.224, 0.054, 1.800], amplitude: -1.72, width: 0.044}
          - {center: [1.278, -0.180, 1.782], amplitude: -0.99, width: 0.038}
          - {center: [1.476, -0.144, 1.566], amplitude: -1.22, width: 0.045}
          - {center: [1.386, -0.018, 1.674], amplitude: -1.99, width: 0.054}
          - {center: [1.368, 0.126, 1.656], amplitude: -1.47, width: 0.060}
          - {center: [1.404, 0.144, 1.620], amplitude: -0.82, width: 0.048}
          - {center: [1.494, 0.054, 1.512], amplitude: -0.66, width: 0.031}
          - {center: [1.530, -0.090, 1.476], amplitude: -1.25, width: 0.058}
          - {center: [1.404, 0.198, 1.638], amplitude: -1.48, width: 0.045}
          - {center: [1.494, -0.144, 1.548], amplitude: -0.95, width: 0.030}
          - {center: [1.404, 0.018, 1.638], amplitude: -0.87, width: 0.051}
          - {center: [1.278, 0.126, 1.800], amplitude: -1.12, width: 0.030}
          - {center: [1.494, -0.090, 1.512], amplitude: -1.76, width: 0.035}
          - {center: [1.350, -0.036, 1.656], amplitude: -1.83, width: 0.045}
          - {center: [1.494, -0.126, 1.548], amplitude: -1.79, width: 0.049}
          - {center: [1.620, 0.018, 1.386], amplitude: -0.73, width: 0.046}
          - {center: [1.296, -0.144, 1.746], amplitude: -1.31, width: 0.056}
          - {center: [1.368, 0.090, 1.710], amplitude: -1.44, width: 0.032}
          - {center: [1.458, 0.000, 1.584], amplitude: -1.14, width: 0.040}
          - {center: [1.530, 0.162, 1.512], amplitude: -1.74, width: 0.041}
          - {center: [1.566, 0.000, 1.476], amplitude: -1.97, width: 0.048}
          - {center: [1.386, -0.072, 1.620], amplitude: -1.49, width: 0.050}
          - {center: [1.404, 0.198, 1.674], amplitude: -0.81, width: 0.043}
          - {center: [1.422, -0.018, 1.584], amplitude: -1.16, width: 0.033}
          - {center: [1.530, -0.054, 1.530], amplitude: -1.95, width: 0.036}
          - {center: [1.656, -0.072, 1.332], amplitude: -1.02, width: 0.056}
          - {center: [1.170, -0.162, 1.872], amplitude: -2.50, width: 0.050}
  # A 2 cm valley from the bottom of the space up into the top band, deepening towards it:
  # beads 2 cm apart, whose sum is about 2.5 beads deep.
  - name: diagonal_valley
    scenario: paper_fig22.yaml
    set:
      energy.e_bound: 700
      energy.e_threshold: 210
      policy.start.center: [1.60, 0.0, 1.35]
      policy.start.radius: 0.12
      noise.field:
        kind: gaussians
        base: 8.0
        terms:
          - {center: [1.620, -0.162, 1.404], amplitude: -0.80, width: 0.020}
          - {center: [1.608, -0.152, 1.417], amplitude: -0.83, width: 0.020}
          - {center: [1.596, -0.142, 1.430], amplitude: -0.87, width: 0.020}
          - {center: [1.585, -0.133, 1.443], amplitude: -0.90, width: 0.020}
          - {center: [1.573, -0.123, 1.455], amplitude: -0.94, width: 0.020}
          - {center: [1.561, -0.113, 1.468], amplitude: -0.97, width: 0.020}
          - {center: [1.549, -0.103, 1.481], amplitude: -1.01, width: 0.020}
          - {center: [1.537, -0.094, 1.494], amplitude: -1.04, width: 0.020}
          - {center: [1.525, -0.084, 1.507], amplitude: -1.07, width: 0.020}
          - {center: [1.514, -0.074, 1.520], amplitude: -1.11, width: 0.020}
          - {center: [1.502, -0.064, 1.533], amplitude: -1.14, width: 0.020}
          - {center: [1.490, -0.055, 1.545], amplitude: -1.18, width: 0.020}
          - {center: [1.478, -0.045, 1.558], amplitude: -1.21, width: 0.020}
          - {center: [1.466, -0.035, 1.571], amplitude: -1.25, width: 0.020}
          - {center: [1.454, -0.025, 1.584], amplitude: -1.28, width: 0.020}
          - {center: [1.443, -0.015, 1.597], amplitude: -1.31, width: 0.020}
          - {center: [1.431, -0.006, 1.610], amplitude: -1.35, width: 0.020}
          - {center: [1.419, 0.004, 1.623], amplitude: -1.38, width: 0.020}
          - {center: [1.407, 0.014, 1.635], amplitude: -1.42, width: 0.020}
          - {center: [1.395, 0.024, 1.648], amplitude: -1.45, width: 0.020}
          - {center: [1.383, 0.033, 1.661], amplitude: -1.49, width: 0.020}
          - {center: [1.372, 0.043, 1.674], amplitude: -1.52, width: 0.020}
          - {center: [1.360, 0.053, 1.687], amplitude: -1.55, width: 0.020}
          - {center: [1.348, 0.063, 1.700], amplitude: -1.59, width: 0.020}
          - {center: [1.336, 0.073, 1.713], amplitude: -1.62, width: 0.020}
          - {center: [1.324, 0.082, 1.725], amplitude: -1.66, width: 0.020}
          - {center: [1.312, 0.092, 1.738], amplitude: -1.69, width: 0.020}
          - {center: [1.301, 0.102, 1.751], amplitude: -1.73, width: 0.020}
          - {center: [1.289, 0.112, 1.764], amplitude: -1.76, width: 0.020}
          - {center: [1.277, 0.121, 1.777], amplitude: -1.79, width: 0.020}
          - {center: [1.265, 0.131, 1.790], amplitude: -1.83, width: 0.020}
          - {center: [1.253, 0.141, 1.803], amplitude: -1.86, width: 0.020}
          - {center: [1.241, 0.151, 1.815], amplitude: -1.90, width: 0.020}
          - {center: [1.230, 0.160, 1.828], amplitude: -1.93, width: 0.020}
          - {center: [1.218, 0.170, 1.841], amplitude: -1.97, width: 0.020}
          - {center: [1.206, 0.180, 1.854], amplitude: -2.00, width: 0.020}
  # An overhead lamp's bright spot (a wide well centred in the top band) cut through its middle
  # by the shadow band of a beam (a ridge of narrow bumps along y).
  - name: lamp_shadow
    scenario: paper_fig22.yaml
    set:
      energy.e_bound: 700
      energy.e_threshold: 210
      policy.start.center: [1.60, 0.0, 1.35]
      policy.start.radius: 0.12
      noise.field:
        kind: gaussians
        base: 8.0
        terms:
          - {center: [1.206, 0.000, 1.854], amplitude: -5.00, width: 0.150}
          - {center: [1.216, -0.220, 1.854], amplitude: 4.50, width: 0.025}
          - {center: [1.216, -0.180, 1.854], amplitude: 4.50, width: 0.025}
          - {center: [1.216, -0.140, 1.854], amplitude: 4.50, width: 0.025}
          - {center: [1.216, -0.100, 1.854], amplitude: 4.50, width: 0.025}
          - {center: [1.216, -0.060, 1.854], amplitude: 4.50, width: 0.025}
          - {center: [1.216, -0.020, 1.854], amplitude: 4.50, width: 0.025}
          - {center: [1.216, 0.020, 1.854], amplitude: 4.50, width: 0.025}
          - {center: [1.216, 0.060, 1.854], amplitude: 4.50, width: 0.025}
          - {center: [1.216, 0.100, 1.854], amplitude: 4.50, width: 0.025}
          - {center: [1.216, 0.140, 1.854], amplitude: 4.50, width: 0.025}
          - {center: [1.216, 0.180, 1.854], amplitude: 4.50, width: 0.025}
          - {center: [1.216, 0.220, 1.854], amplitude: 4.50, width: 0.025}
