# Sensor layout of a site bag (crossover_twin, docs/site-bag-format.md).
# lateral_offset_m: y from the Down-line centreline [m], + towards the 6ft;
# x_m: chainage of the bearer along the Down line [m]; range_g: full scale [g].
format: crossover_twin/sensors
version: 1
site: default
site_fingerprint: {name: default, bearers: 211, sha256: 7ac89a8cf47ac738}
sensors:
- {id: D042_cess, line: down, bearer: 42, side: cess, lateral_offset_m: -1.15, sample_rate_hz: 400.0, range_g: 4.0, kind: mems,
  x_m: 45.0395}
- {id: D046_cess, line: down, bearer: 46, side: cess, lateral_offset_m: -1.15, sample_rate_hz: 400.0, range_g: 4.0, kind: mems,
  x_m: 48.2942}
- {id: D046_6ft, line: down, bearer: 46, side: 6ft, lateral_offset_m: 1.15, sample_rate_hz: 400.0, range_g: 4.0, kind: mems,
  x_m: 48.2942}
- {id: D050_cess, line: down, bearer: 50, side: cess, lateral_offset_m: -1.15, sample_rate_hz: 400.0, range_g: 4.0, kind: mems,
  x_m: 51.3661}
