/* Framing, CRC and packing: little-endian fixed layouts (docs/rig-protocol.md). */
#include "parkact_fw.h"

#include <string.h>

uint16_t pa_crc16(const uint8_t *data, size_t n)
{
    /* CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor (check 0x29B1) */
    uint16_t crc = 0xFFFFu;
    for (size_t i = 0; i < n; ++i) {
        crc ^= (uint16_t)((uint16_t)data[i] << 8);
        for (int b = 0; b < 8; ++b)
            crc = (uint16_t)((crc & 0x8000u) ? ((unsigned)crc << 1) ^ 0x1021u : (unsigned)crc << 1);
    }
    return crc;
}

size_t pa_cobs_encode(const uint8_t *in, size_t n, uint8_t *out)
{
    size_t code_at = 0, o = 1;
    uint8_t code = 1;
    for (size_t i = 0; i < n; ++i) {
        if (in[i] == 0) {
            out[code_at] = code;
            code_at = o++;
            code = 1;
        } else {
            out[o++] = in[i];
            if (++code == 0xFF) {
                out[code_at] = code;
                code_at = o++;
                code = 1;
            }
        }
    }
    out[code_at] = code;
    return o;
}

size_t pa_cobs_decode(const uint8_t *in, size_t n, uint8_t *out)
{
    size_t i = 0, o = 0;
    while (i < n) {
        uint8_t code = in[i++];
        if (code == 0 || i + code - 1 > n)
            return 0;
        for (uint8_t k = 1; k < code; ++k) {
            if (in[i] == 0)
                return 0;
            out[o++] = in[i++];
        }
        if (code != 0xFF && i < n)
            out[o++] = 0;
    }
    return o;
}

size_t pa_frame_encode(const uint8_t *payload, size_t n, uint8_t *frame)
{
    uint8_t buf[PA_MAX_PAYLOAD + 2];
    if (n > PA_MAX_PAYLOAD)
        return 0;
    memcpy(buf, payload, n);
    uint16_t crc = pa_crc16(payload, n);
    buf[n] = (uint8_t)(crc & 0xFF);
    buf[n + 1] = (uint8_t)(crc >> 8);
    size_t len = pa_cobs_encode(buf, n + 2, frame);
    frame[len++] = 0;
    return len;
}

size_t pa_frame_decode(const uint8_t *frame, size_t n, uint8_t *payload)
{
    uint8_t buf[PA_MAX_FRAME];
    if (n < 2 || n > sizeof buf)
        return 0;
    size_t len = pa_cobs_decode(frame, n, buf);
    if (len < 3 || len - 2 > PA_MAX_PAYLOAD)
        return 0;
    uint16_t crc = (uint16_t)(buf[len - 2] | (buf[len - 1] << 8));
    if (crc != pa_crc16(buf, len - 2))
        return 0;
    memcpy(payload, buf, len - 2);
    return len - 2;
}

/* ---- little-endian fields ---- */
static uint8_t *put8(uint8_t *p, uint8_t v) { *p++ = v; return p; }
static uint8_t *put16(uint8_t *p, uint16_t v) { *p++ = (uint8_t)v; *p++ = (uint8_t)(v >> 8); return p; }
static uint8_t *put32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < 4; ++i)
        *p++ = (uint8_t)(v >> (8 * i));
    return p;
}
static uint16_t get16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static uint32_t get32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

size_t pa_pack_hello(uint16_t version, uint8_t *out)
{
    uint8_t *p = put16(put8(out, PA_MSG_HELLO), version);
    return (size_t)(p - out);
}

size_t pa_pack_hello_ack(const pa_hello_ack *h, uint8_t *out)
{
    uint8_t *p = put8(out, PA_MSG_HELLO_ACK);
    p = put32(put8(put32(put16(p, h->version), h->board_id), h->adc_bits), h->firmware_build);
    return (size_t)(p - out);
}

size_t pa_pack_config(uint8_t type, const pa_config *c, uint8_t *out)
{
    uint8_t *p = put8(out, type);
    p = put32(p, c->control_period_us);
    p = put16(p, c->watchdog_ms);
    p = put16(p, c->brake_ms);
    p = put32(p, c->pwm_frequency_hz);
    p = put16(p, c->duty_limit_q15);
    return (size_t)(p - out);
}

size_t pa_pack_command(const pa_command *c, uint8_t *out)
{
    uint8_t *p = put8(out, PA_MSG_COMMAND);
    p = put16(p, c->seq);
    p = put8(p, c->enable);
    p = put16(p, (uint16_t)c->duty_q15);
    p = put16(p, c->answers_sample_seq);
    return (size_t)(p - out);
}

size_t pa_pack_sample(const pa_sample *s, uint8_t *out)
{
    uint8_t *p = put8(out, PA_MSG_SAMPLE);
    p = put16(p, s->seq);
    p = put32(p, s->mcu_time_us);
    p = put16(p, s->pot_counts);
    p = put16(p, s->current_counts);
    p = put16(p, s->supply_counts);
    p = put8(p, s->bridge_state);
    p = put8(p, s->flags);
    p = put16(p, s->faults);
    p = put16(p, s->last_command_seq);
    p = put16(p, (uint16_t)s->duty_q15);
    return (size_t)(p - out);
}

size_t pa_pack_fault(uint16_t faults, uint8_t code, uint8_t *out)
{
    uint8_t *p = put8(put16(put8(out, PA_MSG_FAULT), faults), code);
    return (size_t)(p - out);
}

int pa_unpack_config(const uint8_t *p, size_t n, pa_config *c)
{
    if (n != PA_LEN_CONFIG || (p[0] != PA_MSG_CONFIG && p[0] != PA_MSG_CONFIG_ACK))
        return 0;
    c->control_period_us = get32(p + 1);
    c->watchdog_ms = get16(p + 5);
    c->brake_ms = get16(p + 7);
    c->pwm_frequency_hz = get32(p + 9);
    c->duty_limit_q15 = get16(p + 13);
    return 1;
}

int pa_unpack_command(const uint8_t *p, size_t n, pa_command *c)
{
    if (n != PA_LEN_COMMAND || p[0] != PA_MSG_COMMAND)
        return 0;
    c->seq = get16(p + 1);
    c->enable = p[3];
    c->duty_q15 = (int16_t)get16(p + 4);
    c->answers_sample_seq = get16(p + 6);
    return 1;
}

int pa_unpack_sample(const uint8_t *p, size_t n, pa_sample *s)
{
    if (n != PA_LEN_SAMPLE || p[0] != PA_MSG_SAMPLE)
        return 0;
    s->seq = get16(p + 1);
    s->mcu_time_us = get32(p + 3);
    s->pot_counts = get16(p + 7);
    s->current_counts = get16(p + 9);
    s->supply_counts = get16(p + 11);
    s->bridge_state = p[13];
    s->flags = p[14];
    s->faults = get16(p + 15);
    s->last_command_seq = get16(p + 17);
    s->duty_q15 = (int16_t)get16(p + 19);
    return 1;
}
