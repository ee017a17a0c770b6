kind: rank2reward
equation: 'Rank2Reward Eq. 5: log p_RF(s,g) + alpha * (log D - log(1 - D))'
ranking: ../ranking
discriminator: ../discriminator-ens
alpha: 0.5
