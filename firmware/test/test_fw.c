/* Unit tests of the firmware library, run by ctest (tools/test.sh): the shared vectors both ways,
 * then the MCU's rules against a fake HAL. */
#include "parkact_fw.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int failures = 0;
#define CHECK(cond)                                                                       \
    do {                                                                                  \
        if (!(cond)) {                                                                    \
            fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond);      \
            failures++;                                                                   \
        }                                                                                 \
    } while (0)

static size_t unhex(const char *s, uint8_t *out)
{
    size_t n = 0;
    while (s[0] && s[1]) {
        unsigned v;
        sscanf(s, "%2x", &v);
        out[n++] = (uint8_t)v;
        s += 2;
    }
    return n;
}

/* the values of parkact_plant.rig_protocol.vector_messages(), packed here */
static size_t pack_named(const char *name, uint8_t *out)
{
    if (!strcmp(name, "hello")) return pa_pack_hello(PA_PROTOCOL_VERSION, out);
    if (!strcmp(name, "hello_other")) return pa_pack_hello(PA_PROTOCOL_VERSION + 1, out);
    if (!strcmp(name, "hello_ack")) {
        pa_hello_ack h = {PA_PROTOCOL_VERSION, 0x5041524Bu, 12, 20261216u};
        return pa_pack_hello_ack(&h, out);
    }
    if (!strcmp(name, "config") || !strcmp(name, "config_ack")) {
        pa_config c = {1000, 20, 100, 10000, 32112};
        return pa_pack_config(name[6] ? PA_MSG_CONFIG_ACK : PA_MSG_CONFIG, &c, out);
    }
    if (!strcmp(name, "command")) {
        pa_command c = {513, 1, -16384, 0xFFFE};
        return pa_pack_command(&c, out);
    }
    if (!strcmp(name, "command_off")) {
        pa_command c = {0, 0, 0, 0};
        return pa_pack_command(&c, out);
    }
    if (!strcmp(name, "command_release")) {
        pa_command c = {7, PA_CMD_RELEASE_LATCH, 0, 6};
        return pa_pack_command(&c, out);
    }
    if (!strcmp(name, "reset_fault")) { out[0] = PA_MSG_RESET_FAULT; return 1; }
    if (!strcmp(name, "sample")) {
        pa_sample s = {65535, 0x01020304u, 4095, 2048, 2457, PA_BRIDGE_DRIVE, 0, 0x0004, 7, 32767};
        return pa_pack_sample(&s, out);
    }
    if (!strcmp(name, "sample_watchdog")) {
        pa_sample s = {0, 4000000000u, 0, 0, 0, PA_BRIDGE_BRAKE, PA_FLAG_WATCHDOG_TRIPPED, 0x0001, 65535, -32767};
        return pa_pack_sample(&s, out);
    }
    if (!strcmp(name, "fault")) return pa_pack_fault(0x0010, 1, out);
    return 0;
}

static void test_vectors(const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "cannot open %s\n", path);
        exit(2);
    }
    char line[512], name[64], phex[200], fhex[200];
    int n_vectors = 0;
    while (fgets(line, sizeof line, f)) {
        if (line[0] == '#' || sscanf(line, "%63s %199s %199s", name, phex, fhex) != 3)
            continue;
        uint8_t payload[64], frame[80], out[80];
        size_t np = unhex(phex, payload), nf = unhex(fhex, frame);
        size_t n = pack_named(name, out);
        CHECK(n == np && memcmp(out, payload, np) == 0);
        n = pa_frame_encode(payload, np, out);
        CHECK(n == nf && memcmp(out, frame, nf) == 0);
        n = pa_frame_decode(frame, nf - 1, out);        /* without its delimiter */
        CHECK(n == np && memcmp(out, payload, np) == 0);
        frame[nf / 2] ^= 0x10;                           /* one bit flipped: refused */
        CHECK(pa_frame_decode(frame, nf - 1, out) == 0);
        n_vectors++;
    }
    fclose(f);
    CHECK(n_vectors >= 10);
    printf("vectors: %d checked\n", n_vectors);
}

static void test_crc_and_cobs(void)
{
    CHECK(pa_crc16((const uint8_t *)"123456789", 9) == 0x29B1);
    uint8_t zeros[300] = {0}, enc[320], dec[320];
    size_t n = pa_cobs_encode(zeros, sizeof zeros, enc);
    for (size_t i = 0; i < n; ++i)
        CHECK(enc[i] != 0);
    CHECK(pa_cobs_decode(enc, n, dec) == sizeof zeros && memcmp(dec, zeros, sizeof zeros) == 0);
    /* a run of 254 non-zero bytes needs the 0xFF code */
    uint8_t run[254], enc2[260], dec2[260];
    memset(run, 0x55, sizeof run);
    n = pa_cobs_encode(run, sizeof run, enc2);
    CHECK(n == 256 && enc2[0] == 0xFF);
    CHECK(pa_cobs_decode(enc2, n, dec2) == sizeof run && memcmp(dec2, run, sizeof run) == 0);
}

/* ---- a fake HAL ---- */
typedef struct {
    uint32_t now_us;
    int16_t duty;
    uint8_t bridge;
    uint8_t magnet;
    uint16_t adc[3];
    uint8_t tx[4096];
    size_t tx_len;
} fake;

static void f_pwm(void *c, int16_t d) { ((fake *)c)->duty = d; }
static void f_bridge(void *c, uint8_t s) { ((fake *)c)->bridge = s; }
static void f_magnet(void *c, uint8_t powered) { ((fake *)c)->magnet = powered; }
static uint16_t f_adc(void *c, uint8_t ch) { return ((fake *)c)->adc[ch]; }
static uint32_t f_time(void *c) { return ((fake *)c)->now_us; }
static void f_write(void *c, const uint8_t *d, size_t n)
{
    fake *f = c;
    if (f->tx_len + n <= sizeof f->tx) {
        memcpy(f->tx + f->tx_len, d, n);
        f->tx_len += n;
    }
}

/* the frames sent since the last call, decoded: returns how many, the last of type `type` in `last` */
static int take_frames(fake *f, uint8_t type, uint8_t *last, size_t *last_len)
{
    int count = 0;
    size_t start = 0;
    for (size_t i = 0; i < f->tx_len; ++i) {
        if (f->tx[i] != 0)
            continue;
        uint8_t p[64];
        size_t n = pa_frame_decode(f->tx + start, i - start, p);
        if (n && p[0] == type) {
            count++;
            if (last) {
                memcpy(last, p, n);
                *last_len = n;
            }
        }
        start = i + 1;
    }
    f->tx_len = 0;
    return count;
}

static void send_to(pa_mcu *m, const uint8_t *payload, size_t n)
{
    uint8_t frame[PA_MAX_FRAME];
    size_t len = pa_frame_encode(payload, n, frame);
    pa_mcu_rx(m, frame, len);
}

static void command(pa_mcu *m, uint16_t seq, uint8_t enable, int16_t duty)
{
    pa_command c = {seq, enable, duty, 0};
    uint8_t p[PA_LEN_COMMAND];
    send_to(m, p, pa_pack_command(&c, p));
}

static void setup(pa_mcu *m, fake *f)
{
    memset(f, 0, sizeof *f);
    pa_hal hal = {f_pwm, f_bridge, f_adc, f_time, f_write, f_magnet, f};
    pa_mcu_init(m, &hal, 7, 1, 12);
    CHECK(take_frames(f, PA_MSG_HELLO_ACK, NULL, NULL) == 1);      /* announced at power-on */
    uint8_t p[PA_LEN_CONFIG];
    pa_config c = {1000, 20, 100, 10000, 32112};
    send_to(m, p, pa_pack_config(PA_MSG_CONFIG, &c, p));
    CHECK(m->configured);
    CHECK(take_frames(f, PA_MSG_CONFIG_ACK, NULL, NULL) == 1);
}

static void tick_ms(pa_mcu *m, fake *f, int ms)
{
    for (int i = 0; i < ms; ++i) {
        f->now_us += 1000;
        pa_mcu_tick(m);
    }
}

static void test_watchdog_brakes_then_opens(void)
{
    pa_mcu m;
    fake f;
    setup(&m, &f);
    tick_ms(&m, &f, 50);                      /* no command yet: open, no trip */
    CHECK(f.bridge == PA_BRIDGE_OPEN && !(m.faults & PA_FAULT_WATCHDOG));
    CHECK(take_frames(&f, PA_MSG_SAMPLE, NULL, NULL) == 50);
    command(&m, 1, 1, 10000);
    CHECK(f.bridge == PA_BRIDGE_DRIVE && f.duty == 10000);
    tick_ms(&m, &f, 20);                      /* 20 ms: still within the watchdog */
    CHECK(f.bridge == PA_BRIDGE_DRIVE);
    tick_ms(&m, &f, 1);                       /* 21 ms: tripped, braking */
    CHECK(f.bridge == PA_BRIDGE_BRAKE && f.duty == 0 && (m.faults & PA_FAULT_WATCHDOG));
    uint8_t p[64];
    size_t n = 0;
    CHECK(take_frames(&f, PA_MSG_FAULT, NULL, NULL) == 1);
    tick_ms(&m, &f, 99);
    CHECK(f.bridge == PA_BRIDGE_BRAKE);
    tick_ms(&m, &f, 1);                       /* brake_ms later: open */
    CHECK(f.bridge == PA_BRIDGE_OPEN);
    CHECK(take_frames(&f, PA_MSG_SAMPLE, p, &n) == 100);
    pa_sample s;
    CHECK(pa_unpack_sample(p, n, &s) && s.bridge_state == PA_BRIDGE_OPEN && (s.flags & PA_FLAG_WATCHDOG_TRIPPED)
          && (s.faults & PA_FAULT_WATCHDOG) && s.last_command_seq == 1);
    command(&m, 2, 1, -5000);                 /* commands back: drives again, the flag stays latched */
    CHECK(f.bridge == PA_BRIDGE_DRIVE && f.duty == -5000 && (m.faults & PA_FAULT_WATCHDOG));
    uint8_t reset = PA_MSG_RESET_FAULT;
    send_to(&m, &reset, 1);
    CHECK(m.faults == 0);
}

static void test_duty_clamp_and_disable(void)
{
    pa_mcu m;
    fake f;
    setup(&m, &f);
    command(&m, 1, 1, 32767);
    CHECK(f.duty == 32112 && (m.faults & PA_FAULT_DUTY_CLAMPED));
    command(&m, 2, 1, -32767);
    CHECK(f.duty == -32112);
    command(&m, 3, 0, 20000);                 /* disabled: open whatever the duty */
    CHECK(f.bridge == PA_BRIDGE_OPEN && f.duty == 0);
}

static void test_latch_release_survives_the_watchdog(void)
{
    pa_mcu m;
    fake f;
    setup(&m, &f);
    CHECK(f.magnet == 1 && !pa_mcu_latch_released(&m));        /* powered from the start */
    command(&m, 1, PA_CMD_ENABLE, 10000);
    CHECK(f.magnet == 1 && f.bridge == PA_BRIDGE_DRIVE);
    command(&m, 2, PA_CMD_RELEASE_LATCH, 10000);                /* let go, the bridge open */
    CHECK(f.magnet == 0 && f.bridge == PA_BRIDGE_OPEN && pa_mcu_latch_released(&m));
    tick_ms(&m, &f, 100);                                       /* the watchdog keeps it let go */
    uint8_t p[64];
    size_t n = 0;
    pa_sample s;
    CHECK(take_frames(&f, PA_MSG_SAMPLE, p, &n) == 100 && pa_unpack_sample(p, n, &s)
          && (s.flags & PA_FLAG_LATCH_RELEASED) && (s.flags & PA_FLAG_WATCHDOG_TRIPPED) && f.magnet == 0);
    command(&m, 3, PA_CMD_ENABLE, 0);                           /* a command without the bit: powered */
    CHECK(f.magnet == 1 && !pa_mcu_latch_released(&m));
    command(&m, 4, PA_CMD_RELEASE_LATCH, 0);
    uint8_t hello[PA_LEN_HELLO];
    send_to(&m, hello, pa_pack_hello(PA_PROTOCOL_VERSION, hello));
    CHECK(f.magnet == 1);                                       /* a new session starts powered */
}

static void test_unconfigured_and_version(void)
{
    pa_mcu m;
    fake f;
    memset(&f, 0, sizeof f);
    pa_hal hal = {f_pwm, f_bridge, f_adc, f_time, f_write, f_magnet, &f};
    pa_mcu_init(&m, &hal, 7, 1, 12);
    command(&m, 1, 1, 10000);                 /* before CONFIG: ignored, flagged */
    CHECK(f.bridge == PA_BRIDGE_OPEN && (m.faults & PA_FAULT_UNCONFIGURED));
    tick_ms(&m, &f, 5);
    CHECK(take_frames(&f, PA_MSG_SAMPLE, NULL, NULL) == 0);  /* no samples unconfigured */
    uint8_t p[16];
    send_to(&m, p, pa_pack_hello(PA_PROTOCOL_VERSION + 1, p));
    uint8_t ack[64];
    size_t n = 0;
    CHECK(f.tx_len > 0);
    fake copy = f;
    CHECK(take_frames(&copy, PA_MSG_FAULT, NULL, NULL) == 1);
    CHECK(take_frames(&f, PA_MSG_HELLO_ACK, ack, &n) == 1 && n == PA_LEN_HELLO_ACK && ack[1] == PA_PROTOCOL_VERSION);
    CHECK(m.faults & PA_FAULT_VERSION_MISMATCH);
    pa_config c = {1000, 20, 100, 10000, 32112};
    send_to(&m, p, pa_pack_config(PA_MSG_CONFIG, &c, p));
    CHECK(!m.configured);                     /* refused until a HELLO of this version */
    send_to(&m, p, pa_pack_hello(PA_PROTOCOL_VERSION, p));
    send_to(&m, p, pa_pack_config(PA_MSG_CONFIG, &c, p));
    CHECK(m.configured && !(m.faults & PA_FAULT_VERSION_MISMATCH));
    pa_config bad = {10, 20, 100, 10000, 32112};     /* 10 us period: out of range */
    send_to(&m, p, pa_pack_config(PA_MSG_CONFIG, &bad, p));
    CHECK(m.faults & PA_FAULT_BAD_CONFIG);
}

static void test_garbage_is_no_command(void)
{
    pa_mcu m;
    fake f;
    setup(&m, &f);
    srand(1);
    uint8_t junk[5000];
    for (size_t i = 0; i < sizeof junk; ++i)
        junk[i] = (uint8_t)rand();
    pa_mcu_rx(&m, junk, sizeof junk);
    CHECK(f.bridge == PA_BRIDGE_OPEN);                 /* no motion from noise */
    CHECK(m.frames_bad > 0 && (m.faults & PA_FAULT_BAD_FRAME));
    uint8_t z = 0;
    pa_mcu_rx(&m, &z, 1);
    command(&m, 9, 1, 1234);                           /* and the next good frame is taken */
    CHECK(f.bridge == PA_BRIDGE_DRIVE && f.duty == 1234 && m.last_command_seq == 9);
    /* a frame split across calls, as a UART delivers it */
    pa_command c = {10, 1, 4321, 0};
    uint8_t p[PA_LEN_COMMAND], frame[PA_MAX_FRAME];
    size_t len = pa_frame_encode(p, pa_pack_command(&c, p), frame);
    for (size_t i = 0; i < len; ++i)
        pa_mcu_rx(&m, frame + i, 1);
    CHECK(f.duty == 4321 && m.last_command_seq == 10);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: %s firmware/test/vectors.txt\n", argv[0]);
        return 2;
    }
    test_vectors(argv[1]);
    test_crc_and_cobs();
    test_watchdog_brakes_then_opens();
    test_duty_clamp_and_disable();
    test_latch_release_survives_the_watchdog();
    test_unconfigured_and_version();
    test_garbage_is_no_command();
    if (failures) {
        fprintf(stderr, "%d check(s) failed\n", failures);
        return 1;
    }
    printf("firmware: all checks passed\n");
    return 0;
}
