kind: tta
member: ../hold_r-seed2
draws: 8
crop_scale: 0.8
shift_pad: 4
seed: 0
