kind: ensemble
members:
- ../hold_r
- ../hold_r-seed1
- ../hold_r-seed2
seeds:
- 0
- 1
- 2
