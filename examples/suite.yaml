# A small benchmark of the example policy beside two built-in ones:
#   cd examples && etsearch bench policies suite.yaml --seeds 2 --workers 1 --out /tmp/bench
name: example_suite
seeds: 3
policies: [paper, random, "cheapest_policy:CheapestFirst"]
set: {space.grid_resolution: 0.08}
scenarios:
  - {name: two_minimum, scenario: ../scenarios/paper_fig22.yaml}
