# Sensor layout of a site bag (crossover_twin, docs/site-bag-format.md).
# lateral_offset_m: y from the Down-line centreline [m], + towards the 6ft;
# x_m: chainage of the bearer along the Down line [m]; range_g: full scale [g].
format: crossover_twin/sensors
version: 1
site: default (crop of bags/examples/site_example)
sensors:
- {id: D030_cess, line: down, bearer: 30, side: cess, lateral_offset_m: -1.1, sample_rate_hz: 400.0, range_g: 4.0, kind: mems,
  x_m: 19.5}
- {id: D030_6ft, line: down, bearer: 30, side: 6ft, lateral_offset_m: 1.1, sample_rate_hz: 400.0, range_g: 4.0, kind: mems,
  x_m: 19.5}
