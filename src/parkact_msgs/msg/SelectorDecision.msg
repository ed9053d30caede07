# The selector's latest decision on a driver's request (a topic request or a Shift goal):
# published on /parkact/selector/decision for every request, so a client sees why one was refused.
std_msgs/Header header
# the gear code asked for (GearRequest constants; any value as received)
uint8 gear
# where it came from: the request's source, or "action" for a Shift goal
string source
bool accepted
# "accepted: ..." or "refused: <why>"
string reason
# requests accepted / refused since the selector started
uint32 accepted_count
uint32 refused_count
