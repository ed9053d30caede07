"""The sensors of the rig, as the microcontroller's ADC sees them (thesis 4.2).

Position: a Bourns linear potentiometer on the **drive runner** (30 mm stroke) read by a
12-bit ADC (~7 um/count). Current: an ACS712ELC-20A (100 mV/A around 2.5 V, 1.5 % gain
error) read by a 12-bit ADC over 5 V (~12 mA/count). Both add seeded Gaussian noise, so
runs are reproducible. Faults: the pot's wiper open (the ADC reads a rail), the pot stuck
(its last reading), the current sensor's output open (0 V, i.e. far outside +-20 A). The
supply rail reaches the ADC through a resistive divider (assumed: the thesis names none).
"""
from __future__ import annotations

import numpy as np

from .params import CurrentSensorParams, PositionSensorParams, SupplySensorParams


def adc_counts(fraction: float, bits: int) -> int:
    """An ideal ADC: ``fraction`` of full scale -> counts, rounded and clipped to its range."""
    full_scale = 2 ** bits - 1
    if not fraction > 0.0:                  # (a NaN reads as the bottom rail too)
        return 0
    if fraction >= 1.0:                     # clipped before rounding: an infinite input is a rail, not an error
        return full_scale
    return int(min(round(fraction * full_scale), full_scale))


class PositionSensor:
    """Potentiometer + ADC: ``read(r)`` -> measured drive-runner position, m."""

    def __init__(self, params: PositionSensorParams, rng: np.random.Generator):
        self.p = params
        self._rng = rng
        self._full_scale = 2 ** params.adc_bits - 1
        self.open = False
        self.stuck = False
        #: faults: the wiper's offset (a slipped mounting) and extra noise (a worn track), m
        self.fault_offset_m = 0.0
        self.fault_noise_m = 0.0
        self.fault_drift_m_per_s = 0.0       # a drifting wiper: the offset grows at this rate
        self._last_m = params.zero_offset_m

    def counts(self, position_m: float) -> int:
        if self.open:
            return self._full_scale          # wiper open: pulled up to the rail
        noise_m = self._rng.normal(0.0, self.p.noise_std_m)
        if self.fault_noise_m > 0.0:
            noise_m += self._rng.normal(0.0, self.fault_noise_m)
        x = (position_m + self.fault_offset_m - self.p.zero_offset_m + noise_m) / self.p.stroke_m
        return adc_counts(x, self.p.adc_bits)

    def read(self, position_m: float) -> float:
        if self.stuck and not self.open:
            return self._last_m
        value = self.p.zero_offset_m + self.counts(position_m) / self._full_scale * self.p.stroke_m
        self._last_m = value
        return value

    @property
    def rail_high_m(self) -> float:
        return self.p.zero_offset_m + self.p.stroke_m


class CurrentSensor:
    """ACS712 + ADC: ``read(i)`` -> measured current, A (signed)."""

    def __init__(self, params: CurrentSensorParams, rng: np.random.Generator):
        self.p = params
        self._rng = rng
        self._full_scale = 2 ** params.adc_bits - 1
        self.open = False
        self.fault_offset_a = 0.0            # a fault: the Hall sensor's zero drifted, as current

    def counts(self, current_a: float) -> int:
        """The ADC's raw counts for ``current_a`` flowing (what the rig's MCU sends)."""
        p = self.p
        if self.open:
            volts = 0.0                      # output open: the ADC input pulled to ground
        else:
            i = current_a * (1.0 + p.gain_error) + p.offset_a + self.fault_offset_a + self._rng.normal(0.0, p.noise_std_a)
            volts = p.zero_v + p.sensitivity_v_per_a * i
        return adc_counts(volts / p.adc_reference_v, p.adc_bits)

    def read(self, current_a: float) -> float:
        p = self.p
        return (self.counts(current_a) / self._full_scale * p.adc_reference_v - p.zero_v) / p.sensitivity_v_per_a


class SupplySensor:
    """Divider + ADC on the actuator's supply rail: ``read(v)`` -> measured supply voltage, V."""

    def __init__(self, params: SupplySensorParams, rng: np.random.Generator):
        self.p = params
        self._rng = rng
        self._full_scale = 2 ** params.adc_bits - 1

    def counts(self, supply_v: float) -> int:
        p = self.p
        volts = (supply_v + self._rng.normal(0.0, p.noise_std_v)) * p.divider_ratio
        return adc_counts(volts / p.adc_reference_v, p.adc_bits)

    def read(self, supply_v: float) -> float:
        p = self.p
        return self.counts(supply_v) / self._full_scale * p.adc_reference_v / p.divider_ratio
