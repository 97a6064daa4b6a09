# Rail deflection under each wheel for one passage and coupling iteration
# (track_simulator -> vehicle_contact). Same shape and time base as WheelRailForces.

std_msgs/Header header     # stamp: wall/sim time of publication; frame_id: "site"
uint64 passage_id          # the TrainPassage this belongs to (e.g. 17)
uint64 degradation_revision # DegradationState.revision of the track this passage runs on: one
                           # revision for every iteration of a passage (e.g. 3; 0 = as built)
float64 t0_s               # time of sample 0 [s] after the passage's header stamp (e.g. 0.0)
float64 dt_s               # sample interval [s] (e.g. 1.0e-4)
uint32 n_steps             # samples per wheel (e.g. 14000)
uint32 n_wheels            # number of wheels (e.g. 8)

string[] wheel_line        # per wheel: "down" or "up" (len n_wheels)
string[] wheel_rail        # per wheel: "cess" or "6ft" (len n_wheels)
float64[] wheel_x0_m       # per wheel: position along x [m] at sample 0 (e.g. -30.0)

float64[] deflection_m     # rail vertical displacement under the wheel [m], positive DOWNWARDS,
                           # row-major [n_steps][n_wheels] (e.g. 1.2e-3)

uint32 iteration           # coupling iteration whose forces produced this deflection (e.g. 1)
float64 residual           # residual reported by the track side [-] (e.g. 0.003; NaN if none)
