# RL Zoo (rl_zoo3) hyperparameters for mjcyl's env: the project's TD3 recipe `td3-latency`
# (mjcyl/training/config.py: `fast` on a torque in τ_max with SB3's TD3, plus the graded reward, training
# episodes 0 or 1 step late and a penalty on the action's change), translated. Origins as there:
# "paper" (Marczewski et al.), "chosen" (our pick), "measured" (docs/training.md); "zoo" marks what
# RL Zoo's format changed. Train, from the repository's root:
#   python -m rl_zoo3.train --algo td3 --env mjcyl/EllipticCylinder-v0 --gym-packages mjcyl \
#     --conf-file hyperparams/td3.yml --env-kwargs task:"'v2v'" backend:"'analytic'" action_type:"'continuous'" \
#     reward:"'graded'" reward_floor:-10.0 episode_steps:256 --eval-freq 10000 --eval-episodes 10 -f logs --seed 0
# --env-kwargs replaces env_kwargs below as a whole (rl_zoo3 2.9.2), so it repeats all of them. The saved
# model observes the wrappers' features, not (θ, ω, θ_ref); to play it with mjcyl:
#   python -m mjcyl.zoo logs/td3/mjcyl-EllipticCylinder-v0_1/best_model.zip v2v-zoo.zip --task v2v
#   mjcyl evaluate --controller td3 --policy v2v-zoo.zip --task v2v --backend analytic
# One recipe for both tasks (the project ships `td3` for v2h, `td3-latency` for v2v). Measured (rl_zoo3
# 2.9.2, seed 0, 200 k steps, 10-11 min on one shared core): best_model.zip ISE 1.048 x the DP's on v2h
# (hold within 0.9 mrad, also one step late), 1.035 x on v2v (final models 1.074 x, 1.036 x); v2v's hold is
# 18 mrad wide and never settles one step late: RL Zoo keeps the best mean reward from exploring starts, not
# mjcyl train's criterion, which chose the shipped v2v policy (0.4 mrad).
mjcyl/EllipticCylinder-v0:
  env_kwargs:  # what --env-kwargs must repeat, with the task (the env's default: h2v)
    backend: 'analytic'  # chosen: exact rolling, about 9 x faster than MuJoCo
    action_type: 'continuous'  # chosen: a smooth torque; the env's default action units, Box(-1, 1) in τ_max
    reward: 'graded'  # measured: eq. 2 pays alike anywhere within 20 mrad, and v2v's holds sat 7-15 mrad off
    reward_floor: -10.0  # measured (fast): caps the penalties of fast, far states that swamp the fit
    episode_steps: 256  # measured (fast): short episodes from many starts; the time limit bootstraps
  env_wrapper:  # innermost first
    - mjcyl.zoo.TorqueChangePenalty:
        action_penalty: 0.3  # measured: 0.1 never held one step late; 0.3 did (v2v, seed 0)
    - mjcyl.zoo.ExploringStarts:
        explore_fraction: 0.75  # measured (fast): exploring starts over the task's region find the swing-up
        explore_margin: 0.3  # measured (fast): rad beyond θ0 and θ_ref, room for the back-swing
        reward_scale: 0.1  # measured (fast): Q-values of order 1-20
    - mjcyl.zoo.LatencyMix:
        latency: 1  # measured: trained on a perfect sensor the v2v hold drifts out one step late; always one
        # step late it chatters; each episode 0 or 1 step late holds both
    - mjcyl.zoo.SwitchingInputs:
        inputs: 'switching'  # measured (fast): with "scaled" alone h2v braked late (0 of 5 seeds)
  n_envs: 16  # measured (fast): 16 envs a step; zoo: a DummyVecEnv of 16 envs, not one numpy call
  n_timesteps: !!float 2e5  # chosen: td3-latency met every v2v goal in 131-415 s (a stopping rule RL Zoo lacks)
  policy: 'MlpPolicy'
  policy_kwargs: "dict(net_arch=[256, 256], activation_fn=nn.ReLU)"  # measured (fast): 64 or 128 wide never held
  learning_rate: !!float 1e-3  # chosen: SB3's; measured: with 3e-4, 2 of 5 v2v seeds met every goal, 1e-3 5 of 5
  gamma: 0.99  # paper; measured: γ ≤ 0.97 prefers push-and-stall
  batch_size: 256  # measured (fast): 512 no better
  buffer_size: 500000  # chosen: the whole run fits
  learning_starts: 10000  # chosen: 40 vector steps of random play
  train_freq: 1  # chosen: one gradient step per vector step (16 transitions)
  gradient_steps: 1  # chosen
  n_steps: 3  # measured (fast): 1-step TD stalled; 3 found the swing-up in every run
  tau: 0.005  # chosen: SB3's
  noise_type: 'normal'  # chosen: SB3's examples'
  noise_std: 0.1  # chosen: in τ_max; measured: 0.2 and 0.3 no better on h2v
  policy_delay: 2  # chosen: SB3's
  target_policy_noise: 0.2  # chosen: SB3's
  target_noise_clip: 0.5  # chosen: SB3's
