/* parkact rig firmware: the MCU's side of the rig protocol (docs/rig-protocol.md), portable C99.
 *
 * No vendor HAL: a port (STM32, or the host's emulator through ctypes) fills a pa_hal with a
 * handful of functions and calls pa_mcu_rx() with the bytes the UART received and
 * pa_mcu_tick() once per control period from a timer. Everything else is here: framing (COBS,
 * zero delimiter), CRC-16/CCITT-FALSE, packing, the command watchdog, the duty clamp, the fault
 * latch and its reset.
 */
#ifndef PARKACT_FW_H
#define PARKACT_FW_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define PA_PROTOCOL_VERSION 2u   /* 2: COMMAND.enable bit 1 releases the latch */

/* message types: host -> MCU below 0x80, MCU -> host from 0x80 */
enum {
    PA_MSG_HELLO = 0x01,
    PA_MSG_CONFIG = 0x02,
    PA_MSG_COMMAND = 0x03,
    PA_MSG_RESET_FAULT = 0x04,
    PA_MSG_HELLO_ACK = 0x81,
    PA_MSG_CONFIG_ACK = 0x82,
    PA_MSG_SAMPLE = 0x83,
    PA_MSG_FAULT = 0x84
};

/* payload sizes, type byte included (the CRC and the framing come on top) */
enum {
    PA_LEN_HELLO = 3,
    PA_LEN_HELLO_ACK = 12,
    PA_LEN_CONFIG = 15,
    PA_LEN_COMMAND = 8,
    PA_LEN_RESET_FAULT = 1,
    PA_LEN_SAMPLE = 21,
    PA_LEN_FAULT = 4,
    PA_MAX_PAYLOAD = 32,
    /* payload + CRC, COBS-encoded (one overhead byte per 254), + the zero delimiter */
    PA_MAX_FRAME = PA_MAX_PAYLOAD + 2 + 2 + 1
};

/* bridge states (SAMPLE.bridge_state, pa_hal.bridge_set) */
enum { PA_BRIDGE_OPEN = 0, PA_BRIDGE_DRIVE = 1, PA_BRIDGE_BRAKE = 2 };

/* latched fault flags (SAMPLE.faults, FAULT.faults): set when it happens, cleared by RESET_FAULT */
enum {
    PA_FAULT_WATCHDOG = 1u << 0,            /* the command watchdog took the bridge */
    PA_FAULT_BAD_FRAME = 1u << 1,           /* a frame failed its CRC, COBS or length check */
    PA_FAULT_DUTY_CLAMPED = 1u << 2,        /* a command asked more than the duty limit */
    PA_FAULT_UNCONFIGURED = 1u << 3,        /* a command came before an accepted CONFIG */
    PA_FAULT_VERSION_MISMATCH = 1u << 4,    /* HELLO asked for another protocol version */
    PA_FAULT_BAD_CONFIG = 1u << 5           /* a CONFIG out of range was refused */
};

/* SAMPLE.flags */
enum { PA_FLAG_WATCHDOG_TRIPPED = 1u << 0, PA_FLAG_LATCH_RELEASED = 1u << 1 };

/* COMMAND.enable bits: the bridge drives; the holding magnet's supply is cut (the latch lets go,
 * the emergency spring returns the cable to P) */
enum { PA_CMD_ENABLE = 1u << 0, PA_CMD_RELEASE_LATCH = 1u << 1 };

/* FAULT.code: what just happened */
enum { PA_CODE_VERSION_MISMATCH = 1, PA_CODE_BAD_CONFIG = 2, PA_CODE_WATCHDOG = 3 };

/* ADC channels (pa_hal.adc_read) */
enum { PA_ADC_POT = 0, PA_ADC_CURRENT = 1, PA_ADC_SUPPLY = 2 };

typedef struct {
    uint32_t control_period_us;
    uint16_t watchdog_ms;
    uint16_t brake_ms;
    uint32_t pwm_frequency_hz;
    uint16_t duty_limit_q15;
} pa_config;

typedef struct {
    uint16_t seq;
    uint32_t mcu_time_us;
    uint16_t pot_counts, current_counts, supply_counts;
    uint8_t bridge_state;
    uint8_t flags;
    uint16_t faults;
    uint16_t last_command_seq;
    int16_t duty_q15;                       /* the duty applied when sampled */
} pa_sample;

typedef struct {
    uint16_t version;
    uint32_t board_id;
    uint8_t adc_bits;
    uint32_t firmware_build;
} pa_hello_ack;

typedef struct {
    uint16_t seq;
    uint8_t enable;
    int16_t duty_q15;
    uint16_t answers_sample_seq;
} pa_command;

/* what the port implements */
typedef struct {
    void (*pwm_set)(void *ctx, int16_t duty_q15);     /* signed duty, Q15 (32767 = 100 %) */
    void (*bridge_set)(void *ctx, uint8_t state);     /* PA_BRIDGE_* */
    uint16_t (*adc_read)(void *ctx, uint8_t channel); /* PA_ADC_*, raw counts */
    uint32_t (*time_us)(void *ctx);                   /* free-running microseconds */
    void (*uart_write)(void *ctx, const uint8_t *data, size_t n);
    void (*magnet_set)(void *ctx, uint8_t powered);   /* the holding magnet's supply switch */
    void *ctx;
} pa_hal;

/* ---- codec: the same bytes as the host's parkact_plant.rig_protocol -------------------- */
uint16_t pa_crc16(const uint8_t *data, size_t n);             /* CRC-16/CCITT-FALSE */
size_t pa_cobs_encode(const uint8_t *in, size_t n, uint8_t *out);
size_t pa_cobs_decode(const uint8_t *in, size_t n, uint8_t *out);   /* 0: invalid */
/* payload -> frame (CRC appended, COBS, delimiter); returns the frame length */
size_t pa_frame_encode(const uint8_t *payload, size_t n, uint8_t *frame);
/* a frame's bytes between delimiters -> payload; returns its length, 0 if invalid */
size_t pa_frame_decode(const uint8_t *frame, size_t n, uint8_t *payload);

size_t pa_pack_hello(uint16_t version, uint8_t *out);
size_t pa_pack_hello_ack(const pa_hello_ack *h, uint8_t *out);
size_t pa_pack_config(uint8_t type, const pa_config *c, uint8_t *out);   /* CONFIG or CONFIG_ACK */
size_t pa_pack_command(const pa_command *c, uint8_t *out);
size_t pa_pack_sample(const pa_sample *s, uint8_t *out);
size_t pa_pack_fault(uint16_t faults, uint8_t code, uint8_t *out);
int pa_unpack_config(const uint8_t *p, size_t n, pa_config *c);
int pa_unpack_command(const uint8_t *p, size_t n, pa_command *c);
int pa_unpack_sample(const uint8_t *p, size_t n, pa_sample *s);

/* ---- the MCU ------------------------------------------------------------------------------ */
typedef struct {
    pa_hal hal;
    uint32_t board_id, firmware_build;
    uint8_t adc_bits;
    int configured;
    pa_config config;
    uint16_t faults;
    uint16_t sample_seq;
    uint16_t last_command_seq;
    int have_command;
    uint32_t last_command_us;
    int16_t duty_q15;
    uint8_t bridge;
    int latch_released;
    int watchdog_tripped;
    uint32_t watchdog_since_us;
    uint8_t rx[PA_MAX_FRAME * 2];
    size_t rx_len;
    int rx_overflow;
    uint32_t frames_ok, frames_bad;
} pa_mcu;

/* power-on: bridge open, unconfigured; announces itself with a HELLO_ACK (a host that did not
 * ask learns the MCU was reset) */
void pa_mcu_init(pa_mcu *m, const pa_hal *hal, uint32_t board_id, uint32_t firmware_build, uint8_t adc_bits);
void pa_mcu_rx(pa_mcu *m, const uint8_t *data, size_t n);
/* once per control period: the watchdog, then a SAMPLE (configured only) */
void pa_mcu_tick(pa_mcu *m);

/* for a host that holds the MCU as an opaque block (the emulator, through ctypes) */
size_t pa_mcu_size(void);
int pa_mcu_configured(const pa_mcu *m);
uint32_t pa_mcu_period_us(const pa_mcu *m);
uint8_t pa_mcu_bridge(const pa_mcu *m);
int16_t pa_mcu_duty(const pa_mcu *m);
int pa_mcu_watchdog_tripped(const pa_mcu *m);
int pa_mcu_latch_released(const pa_mcu *m);
uint16_t pa_mcu_faults(const pa_mcu *m);
uint32_t pa_mcu_frames_bad(const pa_mcu *m);

#ifdef __cplusplus
}
#endif
#endif
