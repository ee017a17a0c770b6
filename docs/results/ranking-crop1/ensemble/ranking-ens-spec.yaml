kind: ensemble
members: [../ranking, ../ranking-seed1]
seeds: [0, 1]
