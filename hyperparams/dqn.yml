# RL Zoo (rl_zoo3) hyperparameters for mjcyl's env: the project's `fast` DQN (mjcyl/training/config.py),
# translated. Origins as there: "paper" (Marczewski et al.), "chosen" (our pick), "measured"
# (docs/training.md); "zoo" marks what RL Zoo's format changed. Train, from the repository's root:
#   python -m rl_zoo3.train --algo dqn --env mjcyl/EllipticCylinder-v0 --gym-packages mjcyl \
#     --conf-file hyperparams/dqn.yml --env-kwargs task:"'v2h'" backend:"'analytic'" reward_floor:-10.0 \
#     episode_steps:256 --eval-freq 10000 --eval-episodes 10 -f logs --seed 0
# --env-kwargs replaces env_kwargs below as a whole (rl_zoo3 2.9.2), so it repeats the floor and the
# episode length. The saved model observes the wrappers' features, not (θ, ω, θ_ref); to play it with mjcyl:
#   python -m mjcyl.zoo logs/dqn/mjcyl-EllipticCylinder-v0_1/best_model.zip v2h-zoo.zip --task v2h
#   mjcyl evaluate --controller dqn --policy v2h-zoo.zip --task v2h --backend analytic
# Measured (rl_zoo3 2.9.2, seed 0, 300 k steps, 8.5-9 min on one shared core): best_model.zip ISE 1.056 x the
# DP's on v2h, 1.031 x on v2v (the final model 1.062 x, 1.030 x).
mjcyl/EllipticCylinder-v0:
  env_kwargs:  # what --env-kwargs must repeat, with the task (the env's default: h2v)
    backend: 'analytic'  # chosen: exact rolling, about 9 x faster than MuJoCo
    reward: 'normalized'  # paper: eq. 2
    reward_floor: -10.0  # measured: caps the penalties of fast, far states that swamp the fit
    episode_steps: 256  # measured: short episodes from many starts; the time limit bootstraps
  env_wrapper:  # innermost first
    - mjcyl.zoo.ExploringStarts:
        explore_fraction: 0.75  # measured: exploring starts over the task's region find the swing-up
        explore_margin: 0.3  # measured: rad beyond θ0 and θ_ref, room for the back-swing
        reward_scale: 0.1  # measured: Q-values of order 1-20
    - mjcyl.zoo.SwitchingInputs:
        inputs: 'switching'  # measured: with "scaled" alone h2v braked late (0 of 5 seeds)
  n_envs: 16  # measured (fast): 16 envs a step; zoo: a DummyVecEnv of 16 envs, not one numpy call
  n_timesteps: !!float 3e5  # chosen: fast (1 M budget, a stopping rule RL Zoo lacks) met its criterion on v2h, v2v in 20-50 k steps
  policy: 'MlpPolicy'
  policy_kwargs: "dict(net_arch=[256, 256], activation_fn=nn.ReLU)"  # measured: 64 or 128 wide never held the upright
  learning_rate: !!float 2.5e-4  # measured: 5e-4 settled too, at a higher ISE
  gamma: 0.99  # paper; measured: γ ≤ 0.97 prefers push-and-stall
  batch_size: 256  # measured: 512 no better
  buffer_size: 500000  # chosen: the whole run fits
  learning_starts: 10000  # chosen: 40 vector steps of random play
  train_freq: 1  # chosen: one gradient step per vector step (16 transitions)
  gradient_steps: 1  # chosen
  n_steps: 3  # measured: 1-step TD stalled; 3 found the swing-up in every run
  target_update_interval: 2000  # chosen: 125 gradient steps
  tau: 1.0  # measured: Polyak averaging (0.005) no better
  exploration_initial_eps: 1.0  # chosen
  exploration_final_eps: 0.02  # chosen: exploring starts explore, ε need not
  exploration_fraction: 0.333  # zoo: linear to 0.02 over 100 k steps, where fast's ε ← 0.99 ε per episode reaches it
