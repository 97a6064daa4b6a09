# The peers' shared case (bench/shared_case/__init__.py writes this file): 70 m plain track, UIC60,
# pads 120 kN/mm, trackbed 40 kN/mm per rail seat, G44 sleepers every 0.65 m.
site: shared_70m
lines: {down_y_m: 0.0}
params:
  pad_k_kN_per_mm: 120           # rail pad, per rail seat (Table 4.3)
  pad_loss_factor: 0.6           # eq. 4.5
  damping_ref_Hz: 250            # eq. 4.5 reference frequency (rail on pads)
  trackbed_k_kN_per_mm: 40       # per sleeper end, without USP
  trackbed_loss_factor: 1.0
  usp_soft_kN_per_mm: 53.5
  usp_medium_kN_per_mm: 78.5
  elements_per_span: 2           # rail elements between bearers (1-4)
  g44_mass_kg: 312
  g44_length_m: 2.6
  bearer_max_segment_m: 0.4      # semi-flexible long bearers
  flexible_long_bearers: true
  tensionless_supports: true
  connection: rigid
sections:
  60E1: {E_GPa: 210, poisson: 0.3, shear_coefficient: 0.4, area_m2: 0.00767, inertia_m4: 3.0383e-05, mass_kg_per_m: 60.21}   # EN 13674-1 60E1 (UIC60)
rails:
  down_cess: {line: down, side: cess, section: 60E1, running: true}
  down_6ft: {line: down, side: 6ft, section: 60E1, running: true}
bearers:
  - {line: down, number: 0, x_m: 0, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 1, x_m: 0.65, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 2, x_m: 1.3, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 3, x_m: 1.95, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 4, x_m: 2.6, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 5, x_m: 3.25, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 6, x_m: 3.9, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 7, x_m: 4.55, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 8, x_m: 5.2, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 9, x_m: 5.85, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 10, x_m: 6.5, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 11, x_m: 7.15, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 12, x_m: 7.8, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 13, x_m: 8.45, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 14, x_m: 9.1, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 15, x_m: 9.75, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 16, x_m: 10.4, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 17, x_m: 11.05, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 18, x_m: 11.7, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 19, x_m: 12.35, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 20, x_m: 13, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 21, x_m: 13.65, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 22, x_m: 14.3, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 23, x_m: 14.95, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 24, x_m: 15.6, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 25, x_m: 16.25, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 26, x_m: 16.9, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 27, x_m: 17.55, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 28, x_m: 18.2, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 29, x_m: 18.85, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 30, x_m: 19.5, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 31, x_m: 20.15, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 32, x_m: 20.8, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 33, x_m: 21.45, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 34, x_m: 22.1, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 35, x_m: 22.75, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 36, x_m: 23.4, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 37, x_m: 24.05, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 38, x_m: 24.7, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 39, x_m: 25.35, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 40, x_m: 26, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 41, x_m: 26.65, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 42, x_m: 27.3, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 43, x_m: 27.95, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 44, x_m: 28.6, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 45, x_m: 29.25, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 46, x_m: 29.9, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 47, x_m: 30.55, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 48, x_m: 31.2, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 49, x_m: 31.85, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 50, x_m: 32.5, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 51, x_m: 33.15, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 52, x_m: 33.8, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 53, x_m: 34.45, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 54, x_m: 35.1, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 55, x_m: 35.75, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 56, x_m: 36.4, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 57, x_m: 37.05, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 58, x_m: 37.7, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 59, x_m: 38.35, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 60, x_m: 39, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 61, x_m: 39.65, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 62, x_m: 40.3, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 63, x_m: 40.95, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 64, x_m: 41.6, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 65, x_m: 42.25, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 66, x_m: 42.9, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 67, x_m: 43.55, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 68, x_m: 44.2, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 69, x_m: 44.85, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 70, x_m: 45.5, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 71, x_m: 46.15, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 72, x_m: 46.8, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 73, x_m: 47.45, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 74, x_m: 48.1, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 75, x_m: 48.75, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 76, x_m: 49.4, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 77, x_m: 50.05, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 78, x_m: 50.7, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 79, x_m: 51.35, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 80, x_m: 52, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 81, x_m: 52.65, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 82, x_m: 53.3, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 83, x_m: 53.95, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 84, x_m: 54.6, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 85, x_m: 55.25, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 86, x_m: 55.9, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 87, x_m: 56.55, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 88, x_m: 57.2, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 89, x_m: 57.85, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 90, x_m: 58.5, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 91, x_m: 59.15, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 92, x_m: 59.8, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 93, x_m: 60.45, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 94, x_m: 61.1, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 95, x_m: 61.75, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 96, x_m: 62.4, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 97, x_m: 63.05, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 98, x_m: 63.7, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 99, x_m: 64.35, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 100, x_m: 65, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 101, x_m: 65.65, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 102, x_m: 66.3, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 103, x_m: 66.95, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 104, x_m: 67.6, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 105, x_m: 68.25, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 106, x_m: 68.9, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
  - {line: down, number: 107, x_m: 69.55, y_min_m: -1.3, length_m: 2.6, kind: sleeper, usp: none, rails: {down_cess: -0.753, down_6ft: 0.753}}
