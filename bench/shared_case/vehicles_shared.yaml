# The peers' shared case: one wheelset whose two wheels each carry 60.95 kN statically
# (applied load 2 x 60.95 kN - 1813 kg x 9.80665 m/s^2 = 104.120 kN), standing in for the
# peers' quarter car on one rail (the track is symmetric, so each rail sees one such wheel).
vehicles:
  shared_wheel:
    kind: wheelset
    length_m: 3.0
    wheelset: {mass_kg: 1813, roll_inertia_kgm2: 1120, wheel_radius_m: 0.46}
    geometry: {contact_semi_lateral_m: 0.75}
    applied_load_kN: 104.120

consists:
  shared_wheel: [shared_wheel]
