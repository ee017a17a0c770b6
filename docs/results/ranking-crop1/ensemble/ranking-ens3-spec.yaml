kind: ensemble
members: [../ranking, ../ranking-seed1, ../ranking-1thread]
seeds: [0, 1, 0]
