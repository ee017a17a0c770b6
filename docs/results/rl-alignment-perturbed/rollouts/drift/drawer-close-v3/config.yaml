task: drawer-close-v3
reward: perturbed_expert
seed: 500
camera: corner
size: 64
horizon: 150
noise:
- drift
episodes_per_noise: 16
expert_shards:
- data/shards
- data/shards-eval
reward_run: null
