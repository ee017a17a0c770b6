kind: ensemble
members:
- ../discriminator
- ../discriminator-seed1
- ../discriminator-seed2
seeds:
- 0
- 1
- 2
