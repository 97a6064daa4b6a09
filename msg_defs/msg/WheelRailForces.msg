# Wheel-rail contact force histories of one passage (vehicle_contact -> track_simulator).
# Sample k of wheel j is at time t0_s + k * dt_s and at position
# wheel_x0_m[j] + direction * speed_m_per_s * (k * dt_s).

std_msgs/Header header     # stamp: wall/sim time of publication; frame_id: "site"
uint64 passage_id          # the TrainPassage this belongs to (e.g. 17)
uint64 degradation_revision # DegradationState.revision of the track this passage runs on: one
                           # revision for every iteration of a passage (e.g. 3; 0 = as built)
float64 t0_s               # time of sample 0 [s] after the passage's header stamp (e.g. 0.0)
float64 dt_s               # sample interval [s] (e.g. 1.0e-4)
uint32 n_steps             # number of samples per wheel (e.g. 14000)
uint32 n_wheels            # number of wheels (2 per wheelset; e.g. 8 for one 4-axle vehicle)
float64 speed_m_per_s      # train speed [m/s] (e.g. 50.0)
int8 direction             # +1 towards +x, -1 towards -x (as TrainPassage.direction)

string[] wheel_line        # per wheel: line of the rail it runs on, "down" or "up" (len n_wheels)
string[] wheel_rail        # per wheel: rail name within the line, "cess" or "6ft" (len n_wheels)
float64[] wheel_x0_m       # per wheel: position along x [m] at sample 0 (e.g. -30.0)

float64[] force_n          # contact force [N], positive pressing the rail downwards, row-major
                           # [n_steps][n_wheels], i.e. force_n[k * n_wheels + j] (e.g. 85000.0)

uint32 iteration           # coupling iteration that produced these forces (0 = first guess)
float64 residual           # relative change of forces against the previous iteration, max-norm
                           # over all samples divided by the peak force [-] (e.g. 0.003; NaN if none)
