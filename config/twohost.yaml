# The two-host deployment (`parkact twohost`, parkact_tools/netns.py): the plant in one
# network namespace, controller + selector in another, joined by a veth pair.
plant_address: 10.211.0.1
ctl_address: 10.211.0.2
prefix_len: 24
plant_device: veth-plant
ctl_device: veth-ctl
partition:                    # the link cut mid-shift (real time)
  cut_at_cable_m: 2.0e-3      # cut once the plant's truth shows the cable this far out of P (of 12 mm)
  outage_s: 5.0               # how long the link stays down (at least the controller watchdog + 0.5 s; in
                              # lockstep the plant steps at 50-100 Hz meanwhile: its watchdog opens after 1.2-2.4 s,
                              # beside a busy real-time process after up to 4 s)
  lockstep_idle_s: 0.01       # lockstep: the plant steps on every this much wall time without commands
