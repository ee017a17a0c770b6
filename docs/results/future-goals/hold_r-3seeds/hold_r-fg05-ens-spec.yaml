kind: ensemble
members: [../hold_r-fg05, ../hold_r-fg05-seed1, ../hold_r-fg05-seed2]
seeds: [0, 1, 2]
