# Parameters of the twin's node graph (crossover-twin up --params config/twin.yaml).
# One block per node, keyed /<node>: ros__parameters: (ros2 run ... --ros-args --params-file).
# SI units. The default graph runs the small plain test track (30 sleepers, 18.85 m) with a
# coarse step so a passage takes seconds; set site: default and crop_x1_m: 0.0 (in track_simulator,
# vehicle_contact, bearer_sensors AND calibrator) for the whole crossover: the split coupling
# converges there and agrees with the fused solver, with the S&C wheel trajectories too
# (vehicle_contact's site gives its equivalent the crossing's rail sections and the switch and
# nose trajectories; docs/decisions.md, "Split coupling with S&C, session 3"). State files: state_file "" = $CROSSOVER_TWIN_RUN_DIR/<node>.state.yaml
# when that variable is set (else none), "none" = never.
/track_simulator:
  ros__parameters:
    site: plain                 # built-in site name or a site YAML path
    crop_x0_m: -0.1             # keep bearers with x in [crop_x0_m, crop_x1_m] m (x1 <= x0: all)
    crop_x1_m: 18.9
    state_file: ""              # latest DegradationState + published passage ids (atomic), reloaded on start
    initial_degradation: ""     # degradation YAML used when there is no state file yet
    record_interval_s: 0.001    # interval of the bearer-motion histories [s]
/vehicle_contact:
  ros__parameters:
    vehicles_file: ""           # "" = config/vehicles.yaml
    dt_s: 0.0002                # time step of both halves [s]
    tolerance: 0.01             # converged when the rail mismatch under the wheels and the force change are below this [-]
    max_iterations: 6
    record_interval_s: 0.001
    state_file: ""              # seen / pending / done passage ids (atomic), reloaded on start
    answer_timeout_s: 60.0      # re-send the current forces when track_simulator has not answered [s]
    site: plain                 # as track_simulator's: running-rail sections + S&C trajectories ("" = none)
    crop_x0_m: -0.1
    crop_x1_m: 18.9
    sandc_excitation: true      # the site's switch / wing-rail / nose wheel trajectories
/bearer_sensors:
  ros__parameters:
    site: plain
    crop_x0_m: -0.1
    crop_x1_m: 18.9
    sensors_file: ""            # sensors.yaml; "" = both ends of every default_every_n-th Down bearer
    default_every_n: 5
    seed: 1
    range_g: 4.0                # full scale of the emulated ADXL345 [g]
    rest_s: 3.5                 # rest recorded before and after each passage [s]; >= 3 s so the
                                # calibrator's detector (pre 3 s, hold 2.5 s) closes each passage
    rate: 1.0                   # emission speed, x real time (<= 0: all at once)
/calibrator:
  ros__parameters:
    bag: ""                     # a site bag to process at start (optional)
    poll_period_s: 0.5
    site: plain                 # the calibrator's model of the site (as track_simulator's)
    crop_x0_m: -0.1
    crop_x1_m: 18.9
    calibrate_every: 1          # calibrate after every N new passages (0 = never)
    max_passages: 10            # calibrate on the last N passages
    auto: true                  # add effects while the penalised error keeps falling
    dynamic: auto               # dynamic correction of the quasi-static model: auto (by the data) | on | off
    initial_degradation: ""     # the calibration's starting DegradationState (YAML), "" = as built
    default_consist: ""         # train of a passage no event names and the array does not identify ("" = left out)
    match_window_s: 30.0        # a passage is matched to the event stamped within this of it [s]
    idle_close_s: 5.0           # close open passages after this long without an Imu sample [s]
/recorder:
  ros__parameters:
    output: ""                  # "" = bags/runs/rec-<UTC time>; `up --record DIR` sets it
    flush_period_s: 1.0
# The launcher (crossover-twin up) itself; no ROS node reads this block. Restart policy of every
# node (docs/security.md, "Restarts"): restart: never | on-failure (non-zero exit or a signal) |
# always; max_restarts per node over the launcher's run (one more death stops the graph, exit 1);
# backoff_s before the first restart, doubling, at most backoff_max_s. A map under a node's name
# overrides the common keys for that node.
/launcher:
  ros__parameters:
    restart: on-failure
    max_restarts: 5
    backoff_s: 1.0              # [s]
    backoff_max_s: 30.0         # [s]
    recorder:
      backoff_s: 0.5            # [s] a recorder gap loses data: restart it sooner
