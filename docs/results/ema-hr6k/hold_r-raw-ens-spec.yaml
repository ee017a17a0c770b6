kind: ensemble
members: [../hold_r-raw, ../hold_r-raw-seed1, ../hold_r-raw-seed2]
seeds: [0, 1, 2]
