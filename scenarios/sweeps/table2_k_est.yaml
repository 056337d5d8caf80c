# Table 2: sensitivity to K_est with K_sd = 50 1/m. The paper runs these with E_bound = 20 ws and
# E_T = 2 ws: a threshold of a tenth of the budget. Here the budget is Figure 22's 1e4 J (the
# irb4600 drive train) and E_T a tenth of it; the Table A4 form is table2_k_est_table_a4.yaml.
name: table2_k_est
scenario: ../paper_fig22.yaml
seeds: 20
set:
  policy.k_sd: 50.0
  energy.e_bound: 1.0e4
  energy.e_threshold: 1.0e3
vary:
  policy.k_est: [90.0, 70.0, 50.0, 30.0, 10.0, 5.0, 1.0]
