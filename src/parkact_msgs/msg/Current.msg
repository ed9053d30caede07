# Motor current as the current sensor reads it.
std_msgs/Header header
# A, signed
float64 current
