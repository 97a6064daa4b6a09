# Bearer displacement histories under each rail seat for one passage
# (track_simulator -> bearer_sensors, recorder). Arrays per seat are parallel.

std_msgs/Header header           # stamp: the passage's start (TrainPassage header stamp); frame_id: "site"
uint64 passage_id                # the TrainPassage this belongs to (e.g. 17)
uint64 degradation_revision      # DegradationState.revision used for this passage (e.g. 3)
float64 t0_s                     # time of sample 0 [s] after header.stamp (e.g. 0.0)
float64 dt_s                     # sample interval [s] (e.g. 1.0e-4)
uint32 n_steps                   # samples per seat (e.g. 14000)
uint32 n_seats                   # number of rail seats (e.g. 300)

string[] line                    # per seat: "down" or "up"
int32[] bearer                   # per seat: bearer number (e.g. 45)
string[] side                    # per seat: "cess" or "6ft"
float64[] lateral_offset_m       # per seat: lateral offset y [m], + towards the 6ft (e.g. -0.75)

float64[] displacement_m         # bearer vertical displacement [m] at the seat, positive DOWNWARDS,
                                 # row-major [n_steps][n_seats] (e.g. 1.0e-3)

# The bearer displacement where each sensor of /site/sensor_layout is glued (its bearer at its
# lateral offset: TrackModel.sensor_points), the reading the emulated loggers take; empty
# until track_simulator has the sensor layout.
string[] sensor_id                # per sensor: its id (e.g. "D045_6ft")
float64[] sensor_displacement_m   # [m], positive DOWNWARDS, row-major [n_steps][len(sensor_id)]
