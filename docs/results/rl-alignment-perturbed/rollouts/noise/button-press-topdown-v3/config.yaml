task: button-press-topdown-v3
reward: perturbed_expert
seed: 500
camera: corner
size: 64
horizon: 150
noise:
- '0.0'
- '0.3'
- '0.6'
- '1.0'
- random
episodes_per_noise: 8
expert_shards:
- data/shards
- data/shards-eval
reward_run: null
