# The rig's MCU and its serial link as the rig node sees them, one per sample (no ground truth:
# a rig has none). Raw counts as the MCU's ADC read them, beside the calibrated topics, so a
# recording holds what parameter identification and re-calibration need.
uint8 BRIDGE_OPEN=0
uint8 BRIDGE_DRIVE=1
uint8 BRIDGE_BRAKE=2
std_msgs/Header header
# a sample came within link_timeout_s
bool link_up
uint16 sample_seq
uint32 mcu_time_us
uint16 pot_counts
uint16 current_counts
uint16 supply_counts
uint8 bridge_state
# the MCU's command watchdog holds the bridge (braking, then open)
bool watchdog_tripped
# latched MCU faults (docs/rig-protocol.md): bit 0 watchdog, 1 bad frame, 2 duty clamped,
# 3 command while unconfigured, 4 version mismatch, 5 bad config
uint16 mcu_faults
uint16 last_command_seq
# duty applied when sampled, signed fraction of the supply
float64 duty
# s, the last command to the first sample reporting it applied, at that sample's own time (the
# MCU's, on the host's clock; NaN before one) ...
float64 round_trip
# ... and at its arrival on the host (adds the host's scheduling of its serial reader)
float64 round_trip_receipt
uint32 frames
uint32 crc_errors
uint32 lost_frames
uint32 mcu_resets
uint32 watchdog_trips
# the MCU has cut the holding magnet's supply (a command's release bit): the latch lets go
bool latch_released
