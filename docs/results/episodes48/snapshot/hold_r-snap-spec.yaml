kind: ensemble
members:
- ../hold_r-best
- ../hold_r-last
- ../hold_r-seed1-best
- ../hold_r-seed1-last
- ../hold_r-seed2-best
- ../hold_r-seed2-last
seeds:
- 0
- 0
- 1
- 1
- 2
- 2
