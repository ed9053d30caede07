# The vehicle's signals the selector's interlocks need (on /parkact/vehicle: the CAN bridge, a
# test, `ros2 topic pub`). A signal whose *_valid is false is unknown, whatever its value, and is
# never taken as permission.
std_msgs/Header header
# km/h, + forward, - backward
float64 speed_kph
bool brake_pressed
bool ignition_on
bool speed_valid
bool brake_valid
bool ignition_valid
# who sent it: "can", "test", ...
string source
