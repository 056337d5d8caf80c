# The wider policy suite (etsearch bench policies scenarios/policy_suite_wide.yaml).
# Every scenario starts from paper_fig22.yaml (the irb4600 drive train, E_bound = 1e4 J, 2 %
# estimator noise) on a coarse 36 mm grid (271 realistic nodes; the 271 x 271 energy matrix
# takes about 15 s to compute once), under the default return rule (the way back is kept at
# every energy level), and changes the noise field, the start and the budget. Each scenario also
# runs as a "_noisy" variant with 15 % estimator noise. Node coordinates on this grid:
# x = 1.152 + 0.036 i, y = -0.216 + 0.036 j, z = 1.296 + 0.036 k.
name: policy_suite_wide
seeds: 20
policies: [paper, greedy, random, brute_force, gp_ei, safe_bo, paper_confirm]
set:
  space.grid_resolution: 0.036
  policy.return_reserve: always
noisy_variant:
  noise.estimator_noise: 0.15
scenarios:
  # Random smooth fields: six Gaussian terms each, centres uniform in the box, amplitudes
  # uniform in [-4, 2], widths uniform in [0.06, 0.2] m, drawn once with
  # numpy.random.default_rng(1), (2) and (3) and written out here.
  - name: random_smooth_1
    scenario: paper_fig22.yaml
    set:
      noise.field:
        kind: gaussians
        base: 8.0
        terms:
          - {center: [1.428, 0.195, 1.379], amplitude: 1.69, width: 0.104}
          - {center: [1.381, 0.142, 1.532], amplitude: -0.7, width: 0.064}
          - {center: [1.559, 0.016, 1.486], amplitude: 0.73, width: 0.102}
          - {center: [1.397, -0.158, 1.528], amplitude: -2.78, width: 0.097}
          - {center: [1.557, -0.095, 1.575], amplitude: 1.88, width: 0.195}
          - {center: [1.543, 0.018, 1.455], amplitude: -3.04, width: 0.196}
  - name: random_smooth_2
    scenario: paper_fig22.yaml
    set:
      noise.field: &random_smooth_2
        kind: gaussians
        base: 8.0
        terms:
          - {center: [1.293, -0.087, 1.765], amplitude: -3.45, width: 0.144}
          - {center: [1.545, -0.135, 1.328], amplitude: -2.35, width: 0.152}
          - {center: [1.456, -0.151, 1.545], amplitude: 0.02, width: 0.119}
          - {center: [1.494, 0.202, 1.689], amplitude: -1.65, width: 0.086}
          - {center: [1.339, 0.005, 1.809], amplitude: 0.65, width: 0.105}
          - {center: [1.651, -0.013, 1.696], amplitude: -3.36, width: 0.075}
  - name: random_smooth_3
    scenario: paper_fig22.yaml
    set:
      noise.field: &random_smooth_3
        kind: gaussians
        base: 8.0
        terms:
          - {center: [1.198, -0.114, 1.758], amplitude: -0.51, width: 0.073}
          - {center: [1.386, -0.009, 1.388], amplitude: 0.41, width: 0.076}
          - {center: [1.363, 0.007, 1.544], amplitude: -0.48, width: 0.163}
          - {center: [1.668, -0.093, 1.67], amplitude: 0.18, width: 0.101}
          - {center: [1.153, 0.205, 1.468], amplitude: -2.12, width: 0.185}
          - {center: [1.468, -0.012, 1.741], amplitude: -3.82, width: 0.159}
  # A narrow (3 cm) deep well on a node next to where the camera starts, and a wide, shallower
  # decoy farther away: a surrogate that smooths over 3 cm walks away from the well.
  - name: narrow_near_well
    scenario: paper_fig22.yaml
    set:
      noise.field:
        kind: gaussians
        base: 8.0
        terms:
          - {center: [1.44, 0.0, 1.584], amplitude: -6.0, width: 0.03}
          - {center: [1.62, 0.108, 1.764], amplitude: -3.0, width: 0.12}
      policy.start.center: [1.476, 0.036, 1.62]
      policy.start.radius: 0.08
  # A plateau (N = 64 nearly everywhere) with one shallow, wide minimum in the far corner from
  # the start.
  - name: far_plateau_min
    scenario: paper_fig22.yaml
    set:
      noise.field:
        kind: gaussians
        base: 8.0
        terms:
          - {center: [1.62, -0.18, 1.332], amplitude: -1.5, width: 0.1}
      policy.start.center: [1.2, 0.15, 1.8]
      policy.start.radius: 0.1
  # A ridge (a wall of high N at x = 1.40 m) between a mild local minimum at the start and the
  # deep minimum on the other side.
  - name: ridge
    scenario: paper_fig22.yaml
    set:
      noise.field:
        kind: gaussians
        base: 8.0
        terms:
          - {center: [1.22, 0.0, 1.5], amplitude: -1.5, width: 0.08}
          - {center: [1.62, 0.0, 1.6], amplitude: -5.0, width: 0.1}
          - {center: [1.40, -0.15, 1.4], amplitude: 4.0, width: 0.07}
          - {center: [1.40, 0.0, 1.4], amplitude: 4.0, width: 0.07}
          - {center: [1.40, 0.15, 1.4], amplitude: 4.0, width: 0.07}
          - {center: [1.40, -0.15, 1.6], amplitude: 4.0, width: 0.07}
          - {center: [1.40, 0.0, 1.6], amplitude: 4.0, width: 0.07}
          - {center: [1.40, 0.15, 1.6], amplitude: 4.0, width: 0.07}
          - {center: [1.40, -0.15, 1.8], amplitude: 4.0, width: 0.07}
          - {center: [1.40, 0.0, 1.8], amplitude: 4.0, width: 0.07}
          - {center: [1.40, 0.15, 1.8], amplitude: 4.0, width: 0.07}
      policy.start.center: [1.22, 0.0, 1.5]
      policy.start.radius: 0.08
  # A near-flat field: every node within about 7 % of the best N; spending the budget buys
  # almost nothing.
  - name: near_flat
    scenario: paper_fig22.yaml
    set:
      noise.field:
        kind: gaussians
        base: 8.0
        terms:
          - {center: [1.3, 0.1, 1.4], amplitude: -0.28, width: 0.15}
          - {center: [1.55, -0.1, 1.75], amplitude: 0.2, width: 0.15}
  # The same fields under a tight budget (2 kJ, about a dozen moves) and a loose one (30 kJ).
  - name: tight_budget
    scenario: paper_fig22.yaml
    set:
      noise.field: *random_smooth_2
      energy.e_bound: 2000.0
      energy.e_threshold: 600.0
  - name: loose_budget
    scenario: paper_fig22.yaml
    set:
      noise.field: *random_smooth_3
      energy.e_bound: 30000.0
      energy.e_threshold: 9000.0
