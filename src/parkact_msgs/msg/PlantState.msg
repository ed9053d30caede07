# Ground truth of the simulated plant (no real rig publishes this).
std_msgs/Header header
# m, 0 = P
float64 cable_position
# m
float64 drive_runner_position
# rad/s
float64 motor_speed
# A
float64 motor_current
# V, mean armature voltage applied by the bridge
float64 motor_voltage
# V
float64 supply_voltage
# N, emergency spring force between the runners
float64 spring_force
# N, resistant force of the gearbox on the cable
float64 gearbox_force
bool latched
bool magnet_powered
bool bridge_enabled
# m/s
float64 cable_speed
# active plant faults (InjectFault constants as bits: 1 << fault)
uint32 faults
# s of plant time since the last motor command arrived (the bridge watchdog's input)
float64 command_age
