voids:
  - line: down
    bearer: 4
    side: cess
    gap_mm:
      - &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]
      - &l1 [*l0, *l0, *l0, *l0, *l0, *l0, *l0, *l0]
      - &l2 [*l1, *l1, *l1, *l1, *l1, *l1, *l1, *l1]
      - &l3 [*l2, *l2, *l2, *l2, *l2, *l2, *l2, *l2]
