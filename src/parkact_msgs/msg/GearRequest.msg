# A driver's gear request (on /parkact/gear_request) or an accepted one (on /parkact/gear_command).
uint8 GEAR_P=0
uint8 GEAR_NOT_P=1
# reserved for the gear positions named as future work in the thesis (ch. 8)
uint8 GEAR_R=2
uint8 GEAR_N=3
uint8 GEAR_D=4
uint8 GEAR_UNKNOWN=255

std_msgs/Header header
uint8 gear
# who asked: "cli", "can", "action", ...
string source
