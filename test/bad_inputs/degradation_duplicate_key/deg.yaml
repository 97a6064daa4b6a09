voids:
  - line: down
    bearer: 4
    side: cess
    gap_mm: 1.0
    gap_mm: 40.0
