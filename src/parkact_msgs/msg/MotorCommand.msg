# Mean armature voltage asked of the H-bridge, sent every control period.
std_msgs/Header header
# V, within +-supply; the sign sets the direction of rotation
float64 voltage
# false: bridge off (all switches open), the motor coasts
bool enable
# true: the holding magnet's supply cut, so the latch lets go and the emergency spring returns
# the cable to P (the fail-safe when the motor cannot stop a move out of P: an open drive circuit,
# a bridge shut off by undervoltage); false (the default): the magnet is powered from the supply
bool release_latch
