# The first of two synthetic campaigns of the default site for the README's campaigns-over-time
# walk-through (compare, forecast): the demo's voids under the 6ft ends of the Down long bearers
# at the nose, in 2019. tools/grow_voids.py grows them by the settlement law (core/forecast.py)
# to the truth of the later campaign.
voids:
  - {line: down, bearer: 45, side: 6ft, gap_mm: 2.5}
  - {line: down, bearer: 47, side: 6ft, gap_mm: 2.5}
  - {line: down, bearer: 48, side: 6ft, gap_mm: 2.5}
