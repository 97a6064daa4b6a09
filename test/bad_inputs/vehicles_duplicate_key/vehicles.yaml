# Vehicles and consists of crossover_twin (read by crossover_twin/io/vehicles.py).
#
# Units are in the key names. Stiffness and damping are per axlebox (primary) and per side
# (secondary). Omitted keys take the defaults of crossover_twin.core.vehicle.params.VehicleParams,
# which are the Manchester benchmark passenger vehicle.
#
# manchester: Iwnicki (ed.), "The Manchester benchmarks for rail vehicle simulation", Vehicle
#   System Dynamics 30 (1998), vehicle 1. Check against the thesis: sprung mass per axle
#   (32000 + 2*2615)/4 = 9307.5 kg = 91.307 kN, the axle load of thesis §3.2.1.
# mark4, class91, dvt: "-like" vehicles assembled from public figures (tare mass, length,
#   bogie centres, wheelbase, wheel diameter) with suspension values typical of their bogie
#   types; inertias from the body dimensions (m·(L²+h²)/12 pitch, m·(w²+h²)/12 roll, reduced
#   for the mass distribution). They are representative, not manufacturer data.

vehicles:
  manchester:
    kind: car
    length_m: 24.0
    body: {mass_kg: 32000, pitch_inertia_kgm2: 1.97e+6, roll_inertia_kgm2: 5.68e+4}
    bogie: {mass_kg: 2615, pitch_inertia_kgm2: 1476, roll_inertia_kgm2: 1722}
    wheelset: {mass_kg: 1813, roll_inertia_kgm2: 1120, wheel_radius_m: 0.46}
    geometry: {bogie_centres_m: 19.0, wheelbase_m: 2.56, primary_semi_lateral_m: 1.0,
               secondary_semi_lateral_m: 1.0, contact_semi_lateral_m: 0.75}
    primary: {k_MN_per_m: 1.22, c_kNs_per_m: 4.0}
    secondary: {k_MN_per_m: 0.43, c_kNs_per_m: 20.0}

  mark4:            # Mark IV-like coach: ~41 t, 23 m, SIG-type bogies, 914 mm wheels
    kind: car
    length_m: 23.0
    body: {mass_kg: 30200, pitch_inertia_kgm2: 1.30e+6, roll_inertia_kgm2: 4.5e+4}
    bogie: {mass_kg: 2600, pitch_inertia_kgm2: 1500, roll_inertia_kgm2: 1700}
    wheelset: {mass_kg: 1450, roll_inertia_kgm2: 900, wheel_radius_m: 0.457}
    geometry: {bogie_centres_m: 16.0, wheelbase_m: 2.6, primary_semi_lateral_m: 1.0,
               secondary_semi_lateral_m: 1.0, contact_semi_lateral_m: 0.75}
    primary: {k_MN_per_m: 1.0, c_kNs_per_m: 5.0}
    secondary: {k_MN_per_m: 0.35, c_kNs_per_m: 25.0}

  class91:          # Class 91-like locomotive: ~82 t, 19.4 m, body-mounted motors, 1 m wheels
    kind: car
    length_m: 19.4
    body: {mass_kg: 60000, pitch_inertia_kgm2: 1.5e+6, roll_inertia_kgm2: 8.5e+4}
    bogie: {mass_kg: 5600, pitch_inertia_kgm2: 4500, roll_inertia_kgm2: 3500}
    wheelset: {mass_kg: 2600, roll_inertia_kgm2: 1500, wheel_radius_m: 0.5}
    geometry: {bogie_centres_m: 10.5, wheelbase_m: 3.35, primary_semi_lateral_m: 1.0,
               secondary_semi_lateral_m: 1.0, contact_semi_lateral_m: 0.75}
    primary: {k_MN_per_m: 2.6, c_kNs_per_m: 15.0}
    secondary: {k_MN_per_m: 0.9, c_kNs_per_m: 40.0}

  dvt:              # Driving Van Trailer-like: ~44 t, 18.8 m, Mark IV-type bogies
    kind: car
    length_m: 18.8
    body: {mass_kg: 33000, pitch_inertia_kgm2: 1.0e+6, roll_inertia_kgm2: 4.8e+4}
    bogie: {mass_kg: 2600, pitch_inertia_kgm2: 1500, roll_inertia_kgm2: 1700}
    wheelset: {mass_kg: 1450, roll_inertia_kgm2: 900, wheel_radius_m: 0.457}
    geometry: {bogie_centres_m: 12.5, wheelbase_m: 2.6, primary_semi_lateral_m: 1.0,
               secondary_semi_lateral_m: 1.0, contact_semi_lateral_m: 0.75}
    primary: {k_MN_per_m: 1.0, c_kNs_per_m: 5.0}
    secondary: {k_MN_per_m: 0.35, c_kNs_per_m: 25.0}

  wheelset:         # thesis §3.2.1: the Manchester wheelset under its full axle load
    kind: wheelset
    length_m: 3.0
    wheelset: {mass_kg: 1813, roll_inertia_kgm2: 1120, wheel_radius_m: 0.46}
    geometry: {contact_semi_lateral_m: 0.75}
    applied_load_kN: 91.307

consists:
  manchester: [manchester]
  mark4: [mark4]
  class91: [class91]
  intercity: [class91, {vehicle: mark4, count: 9}, dvt]   # 10-car InterCity 225-like set
  wheelset: [wheelset]
consists:
  manchester: [class91]
