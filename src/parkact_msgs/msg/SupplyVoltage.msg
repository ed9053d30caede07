# The actuator's supply rail as the MCU's ADC reads it (through its divider), V.
std_msgs/Header header
float64 voltage
