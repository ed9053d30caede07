# Motor current as the current sensor reads it.
std_msgs/Header header
# A, signed
float64 current
# The plant's own command watchdog holds the bridge (braking, then open) as this was sampled: no
# command reached it in time, so this current is not the last command's. Where a plant does not
# report it, false (the controller then reads every current as its command's).
bool watchdog_tripped
