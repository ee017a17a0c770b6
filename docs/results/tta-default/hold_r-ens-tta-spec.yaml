kind: tta
member: ../hold_r-ens
draws: 8
crop_scale: 0.8
shift_pad: 4
resolution: 64
seed: 0
