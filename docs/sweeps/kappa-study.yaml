# The kappa study: does one subgoal command keep the learned route through it, and for which
# scale kappa and form of the user reward f (the defaults: share, kappa 1)? One subgoal at
# episode 150 of 400, then the task alone; passes_subgoal in summary.csv is the fraction of
# seeds whose final greedy route passes the subgoal (results: docs/sweeps.md). Run it with:
#   varauto sweep docs/sweeps/kappa-study.yaml --out kappa/
maps:
  - {map: office, users: ["subgoal:cubicle@150"]}
  - {map: loop, users: ["subgoal:room-w@150"]}
  - {map: mavhome-lab, users: ["subgoal:via-002@150"]}
settings:
  kappa: [1.0, 5.0, 10.0, 20.0, 40.0]
  user_reward: [linear, normalised, share]
episodes: 400
seeds: 20
seed: 0
