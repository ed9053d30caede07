# Driver gear-request validation and the /parkact/shift action.
selector:
  ros__parameters:
    shift_timeout_s: 10.0     # wall time an action goal may take (lockstep runs faster than real time)
