# Final evaluations of the AUV waypoint experiments beside the 100 random test waypoints:
# name -> {episodes, task overrides}. Merged into trainer.scenarios by the experiments.
seed_test:                  # the seed's test: (0, 0, 0) -> (2, 2, 0) NED, still water (deterministic: 1 episode)
  episodes: 1
  task: {waypoint_mode: fixed, waypoint: [2.0, 2.0, 0.0]}
seed_test_current:          # the same against a 0.21 m/s north-east current plus a Gauss-Markov part (20 draws)
  episodes: 20
  task: {waypoint_mode: fixed, waypoint: [2.0, 2.0, 0.0], current_mean: [0.15, 0.15, 0.0], current_std: 0.05}
