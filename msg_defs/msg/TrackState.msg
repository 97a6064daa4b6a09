# Composite stiffness of the detailed track, per rail seat (track_simulator -> vehicle_contact).
# Arrays are parallel: entry i describes one rail seat (one rail over one bearer).
# Composite stiffness = load / rail displacement for 100 kN on the rail above that bearer.

std_msgs/Header header           # stamp: time the state was computed; frame_id: "site"
uint64 degradation_revision      # DegradationState.revision it was built from (e.g. 3; 0 = none)

string[] line                    # "down" or "up" (e.g. "down")
int32[] bearer                   # bearer number on that line (e.g. 45; plain sleepers may be <= 0)
string[] side                    # rail over the bearer: "cess" or "6ft"
float64[] x_m                    # position of the rail seat along x [m] (e.g. 29.25)
float64[] lateral_offset_m       # lateral offset y of the seat [m], + towards the 6ft (e.g. 0.75)
float64[] k_composite_n_per_m    # composite stiffness [N/m] (e.g. 6.0e7 = 60 kN/mm)
float64[] rail_displacement_m    # static rail displacement under 100 kN [m], + down (e.g. 1.6e-3)
float64[] bearer_displacement_m  # static bearer displacement under 100 kN [m], + down (e.g. 1.1e-3)

# Weld dips of the degradation state it was built from: the wheels' excitation on the vehicle
# side (vehicle_contact adds them to the S&C trajectories, as the fused passage does).
WeldEntry[] welds
