# Mean armature voltage asked of the H-bridge, sent every control period.
std_msgs/Header header
# V, within +-supply; the sign sets the direction of rotation
float64 voltage
# false: bridge off (all switches open), the motor coasts
bool enable
