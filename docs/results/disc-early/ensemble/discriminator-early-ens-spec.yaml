kind: ensemble
members: [../discriminator-early-s0, ../discriminator-early-s1, ../discriminator-early-s2]
seeds: [0, 1, 2]
