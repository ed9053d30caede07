/* The MCU's rules (docs/rig-protocol.md, "The MCU"): the same command watchdog as the simulated
 * plant's (parkact_plant.driver): no valid command for watchdog_ms -> short the armature for
 * brake_ms, then open the bridge; a command coming back drives again. A command's release bit
 * cuts the holding magnet's supply; it stays cut through the watchdog (a spring let go cannot be
 * caught again by the magnet) until a command without it, or a new session. */
#include "parkact_fw.h"

#include <string.h>

/* the limits a CONFIG must respect */
#define PA_PERIOD_MIN_US 100u
#define PA_PERIOD_MAX_US 100000u
#define PA_WATCHDOG_MAX_MS 10000u
#define PA_BRAKE_MAX_MS 10000u
#define PA_PWM_MIN_HZ 1000u
#define PA_PWM_MAX_HZ 100000u

static void send(pa_mcu *m, const uint8_t *payload, size_t n)
{
    uint8_t frame[PA_MAX_FRAME];
    size_t len = pa_frame_encode(payload, n, frame);
    if (len)
        m->hal.uart_write(m->hal.ctx, frame, len);
}

static void send_fault(pa_mcu *m, uint8_t code)
{
    uint8_t p[PA_LEN_FAULT];
    send(m, p, pa_pack_fault(m->faults, code, p));
}

static void set_bridge(pa_mcu *m, uint8_t state, int16_t duty)
{
    m->bridge = state;
    m->duty_q15 = duty;
    m->hal.pwm_set(m->hal.ctx, duty);
    m->hal.bridge_set(m->hal.ctx, state);
}

static void set_latch_released(pa_mcu *m, int released)
{
    m->latch_released = released;
    m->hal.magnet_set(m->hal.ctx, (uint8_t)!released);
}

static void announce(pa_mcu *m)
{
    pa_hello_ack h = {PA_PROTOCOL_VERSION, m->board_id, m->adc_bits, m->firmware_build};
    uint8_t p[PA_LEN_HELLO_ACK];
    send(m, p, pa_pack_hello_ack(&h, p));
}

void pa_mcu_init(pa_mcu *m, const pa_hal *hal, uint32_t board_id, uint32_t firmware_build, uint8_t adc_bits)
{
    memset(m, 0, sizeof *m);
    m->hal = *hal;
    m->board_id = board_id;
    m->firmware_build = firmware_build;
    m->adc_bits = adc_bits;
    set_bridge(m, PA_BRIDGE_OPEN, 0);
    set_latch_released(m, 0);
    announce(m);
}

static int config_valid(const pa_config *c)
{
    return c->control_period_us >= PA_PERIOD_MIN_US && c->control_period_us <= PA_PERIOD_MAX_US
        && c->watchdog_ms >= 1 && c->watchdog_ms <= PA_WATCHDOG_MAX_MS && c->brake_ms <= PA_BRAKE_MAX_MS
        && c->pwm_frequency_hz >= PA_PWM_MIN_HZ && c->pwm_frequency_hz <= PA_PWM_MAX_HZ
        && c->duty_limit_q15 <= 32767u;
}

static void on_command(pa_mcu *m, const pa_command *c)
{
    if (!m->configured) {
        m->faults |= PA_FAULT_UNCONFIGURED;
        return;
    }
    m->last_command_seq = c->seq;
    m->have_command = 1;
    m->last_command_us = m->hal.time_us(m->hal.ctx);
    m->watchdog_tripped = 0;
    set_latch_released(m, (c->enable & PA_CMD_RELEASE_LATCH) != 0);
    if (!(c->enable & PA_CMD_ENABLE)) {
        set_bridge(m, PA_BRIDGE_OPEN, 0);
        return;
    }
    int32_t duty = c->duty_q15, limit = (int32_t)m->config.duty_limit_q15;
    if (duty > limit || duty < -limit) {
        duty = duty > 0 ? limit : -limit;
        m->faults |= PA_FAULT_DUTY_CLAMPED;
    }
    set_bridge(m, PA_BRIDGE_DRIVE, (int16_t)duty);
}

static void on_payload(pa_mcu *m, const uint8_t *p, size_t n)
{
    switch (p[0]) {
    case PA_MSG_HELLO: {
        if (n != PA_LEN_HELLO)
            break;
        uint16_t version = (uint16_t)(p[1] | (p[2] << 8));
        /* a new session: unconfigured, bridge open, until the host's CONFIG */
        m->configured = 0;
        m->have_command = 0;
        m->watchdog_tripped = 0;
        set_bridge(m, PA_BRIDGE_OPEN, 0);
        set_latch_released(m, 0);
        announce(m);
        if (version != PA_PROTOCOL_VERSION) {
            m->faults |= PA_FAULT_VERSION_MISMATCH;
            send_fault(m, PA_CODE_VERSION_MISMATCH);
        } else {
            m->faults &= (uint16_t)~PA_FAULT_VERSION_MISMATCH;
        }
        return;
    }
    case PA_MSG_CONFIG: {
        pa_config c;
        if (!pa_unpack_config(p, n, &c))
            break;
        if ((m->faults & PA_FAULT_VERSION_MISMATCH) || !config_valid(&c)) {
            m->faults |= PA_FAULT_BAD_CONFIG;
            send_fault(m, PA_CODE_BAD_CONFIG);
            return;
        }
        m->config = c;
        m->configured = 1;
        m->have_command = 0;
        m->watchdog_tripped = 0;
        set_bridge(m, PA_BRIDGE_OPEN, 0);
        uint8_t ack[PA_LEN_CONFIG];
        send(m, ack, pa_pack_config(PA_MSG_CONFIG_ACK, &c, ack));
        return;
    }
    case PA_MSG_COMMAND: {
        pa_command c;
        if (!pa_unpack_command(p, n, &c))
            break;
        on_command(m, &c);
        return;
    }
    case PA_MSG_RESET_FAULT:
        if (n != PA_LEN_RESET_FAULT)
            break;
        m->faults = (uint16_t)(m->faults & PA_FAULT_VERSION_MISMATCH);   /* that one is HELLO's to clear */
        return;
    default:
        break;
    }
    /* a valid frame of an unknown type or length */
    m->faults |= PA_FAULT_BAD_FRAME;
    m->frames_bad++;
}

void pa_mcu_rx(pa_mcu *m, const uint8_t *data, size_t n)
{
    for (size_t i = 0; i < n; ++i) {
        uint8_t b = data[i];
        if (b != 0) {
            if (m->rx_len < sizeof m->rx)
                m->rx[m->rx_len++] = b;
            else
                m->rx_overflow = 1;        /* garbage without a delimiter: dropped at the next one */
            continue;
        }
        if (m->rx_len == 0)
            continue;                      /* delimiters back to back */
        uint8_t payload[PA_MAX_PAYLOAD];
        size_t len = m->rx_overflow ? 0 : pa_frame_decode(m->rx, m->rx_len, payload);
        m->rx_len = 0;
        m->rx_overflow = 0;
        if (len == 0) {
            m->faults |= PA_FAULT_BAD_FRAME;
            m->frames_bad++;
            continue;
        }
        m->frames_ok++;
        on_payload(m, payload, len);
    }
}

void pa_mcu_tick(pa_mcu *m)
{
    if (!m->configured)
        return;
    uint32_t now = m->hal.time_us(m->hal.ctx);
    if (m->have_command && !m->watchdog_tripped
        && (uint32_t)(now - m->last_command_us) > (uint32_t)m->config.watchdog_ms * 1000u) {
        m->watchdog_tripped = 1;
        m->watchdog_since_us = now;
        m->faults |= PA_FAULT_WATCHDOG;
        set_bridge(m, m->config.brake_ms ? PA_BRIDGE_BRAKE : PA_BRIDGE_OPEN, 0);
        send_fault(m, PA_CODE_WATCHDOG);
    }
    if (m->watchdog_tripped && m->bridge == PA_BRIDGE_BRAKE
        && (uint32_t)(now - m->watchdog_since_us) >= (uint32_t)m->config.brake_ms * 1000u)
        set_bridge(m, PA_BRIDGE_OPEN, 0);
    pa_sample s;
    s.seq = m->sample_seq++;
    s.mcu_time_us = now;
    s.pot_counts = m->hal.adc_read(m->hal.ctx, PA_ADC_POT);
    s.current_counts = m->hal.adc_read(m->hal.ctx, PA_ADC_CURRENT);
    s.supply_counts = m->hal.adc_read(m->hal.ctx, PA_ADC_SUPPLY);
    s.bridge_state = m->bridge;
    s.flags = (uint8_t)((m->watchdog_tripped ? PA_FLAG_WATCHDOG_TRIPPED : 0)
                        | (m->latch_released ? PA_FLAG_LATCH_RELEASED : 0));
    s.faults = m->faults;
    s.last_command_seq = m->last_command_seq;
    s.duty_q15 = m->duty_q15;
    uint8_t p[PA_LEN_SAMPLE];
    send(m, p, pa_pack_sample(&s, p));
}

size_t pa_mcu_size(void) { return sizeof(pa_mcu); }
int pa_mcu_configured(const pa_mcu *m) { return m->configured; }
uint32_t pa_mcu_period_us(const pa_mcu *m) { return m->config.control_period_us; }
uint8_t pa_mcu_bridge(const pa_mcu *m) { return m->bridge; }
int16_t pa_mcu_duty(const pa_mcu *m) { return m->duty_q15; }
int pa_mcu_watchdog_tripped(const pa_mcu *m) { return m->watchdog_tripped; }
int pa_mcu_latch_released(const pa_mcu *m) { return m->latch_released; }
uint16_t pa_mcu_faults(const pa_mcu *m) { return m->faults; }
uint32_t pa_mcu_frames_bad(const pa_mcu *m) { return m->frames_bad; }
