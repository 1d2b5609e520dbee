/*
 * fuzz_discon.c - libFuzzer harness: the DISCON entry point (generated_c/discon/fowt_hosmc_discon.c,
 * included here so the harness can read its instance table and checksum a restart file it has
 * corrupted), with every host buffer allocated at exactly the size the host claims, so that
 * AddressSanitizer sees any read or write past it.
 *
 * Input: byte 0: bits 0-1 the input file: 0, 1, 2 the shipped keys with format f64, f32, q
 * (bits 2-3 add speed_signal = generator, platform_pitch_rate = ext / zero; bit 4 a parameter
 * override line from the next byte: pitch_min / pitch_max / w_rd / l3 with a value from the
 * byte after), 3: the file's contents are the next 2-byte length (mod 2048) of raw bytes.
 * Then host calls while bytes remain, one op byte each plus its data:
 *   op & 7: the status: 0 first call, 1 running, 2 final (-1), 3 checkpoint (-8), 4 restart
 *           (-9), 5 restart from the last checkpoint corrupted by the next 3 bytes (a 16-bit
 *           offset: below 0x8000 into the file, else into the controller state of the format in
 *           use; then the xor) and, if op bit 3 is set, re-checksummed (so it reaches the
 *           state checks), 6 a raw
 *           float status (4 bytes), 7 running with record 3 changed to the next table entry;
 *   op >> 4: the array: 0-3 500 floats with record 129 = 0 (ROSCO), 4-7 record 129 = the size
 *           (129, 1010, 1011, 3300 floats), 8-11 record 129 = a raw byte, 12-15 like 0-3 plus
 *           the measurements from raw float bytes;
 *   a restart (4, 5) uses the time and record 3 of the last checkpoint (its file name);
 *   then 2 bytes: record 3 (an index into DT_TABLE, or raw) and the measurements: rotor speed
 *   [rad/s] around rated by a signed byte, generator speed = 97 x it (NaN when the byte is
 *   0x80), blade pitch and platform pitch rate by a byte each;
 *   record 49 (message size) = 1 + a byte (the buffer has exactly that many bytes), records
 *   50 / 51 the lengths of accINFILE / avcOUTNAME (with or without the null, by op bit 3).
 * Invariants, besides the sanitizers:
 *   - aviFAIL is -1, 0 or 1; avcMSG is a null-terminated string inside its record-49 buffer;
 *     a failure (-1) says why (a non-empty message, when record 49 leaves room for one);
 *   - a successful call that computed (status 0, 1, -8, -9) wrote records 35-48, 55, 56, 65
 *     sensibly: the collective pitch (45) finite and inside the instance's [pitch_min,
 *     pitch_max], 42-44 equal to it, the torque (47) finite in [0, 1e6], the contactor 1;
 *   - the running instance's controller state passes the generated check_state of its format
 *     (dw_state_check, what a restart checks) after every call;
 *   - no record at or above the array's end is touched (the allocation ends there).
 * Every input starts with an empty instance table; files live in a private folder in /dev/shm
 * (or /tmp), removed at exit.
 */
#define _POSIX_C_SOURCE 200809L
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fowt_hosmc_discon.c"
#include "fuzz_ranges.h"

#define CHECK(c) do { if (!(c)) { __builtin_trap(); } } while (0)

static const float DT_TABLE[8] = {0.01f, 0.00625f, 0.1f, 0.005f, 0.003f, 0.0125f, 1e-6f, 1.0f};
static const long SIZES[4] = {129L, 1010L, 1011L, 3300L};

static char dir[64];
static char infile_path[128];
static char outname[160];
static int trace;

typedef struct {
    const uint8_t *p;
    size_t n;
} bytes_t;

static uint8_t next(bytes_t *b)
{
    uint8_t v = 0u;
    if (b->n > 0u) {
        v = b->p[0];
        b->p++;
        b->n--;
    }
    return v;
}

static float raw_float(bytes_t *b)
{
    float f;
    uint8_t x[4];
    size_t i;
    for (i = 0; i < 4u; i++) {
        x[i] = next(b);
    }
    memcpy(&f, x, sizeof f);
    return f;
}

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void remove_dir(void)
{
    char cmd[128];
    (void)snprintf(cmd, sizeof cmd, "rm -rf %s", dir);
    (void)system(cmd);
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    trace = getenv("FUZZ_DISCON_TRACE") != NULL;
    /* tmpfs when there is one: ext4 flushes a truncated-and-rewritten file on close */
    (void)snprintf(dir, sizeof dir, "%s/fuzz_discon_%ld", access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp",
                   (long)getpid());
    (void)snprintf(infile_path, sizeof infile_path, "%s/in.txt", dir);
    (void)snprintf(outname, sizeof outname, "%s/run.out", dir);
    {
        char cmd[128];
        (void)snprintf(cmd, sizeof cmd, "mkdir -p %s", dir);
        CHECK(system(cmd) == 0);
    }
    CHECK(atexit(remove_dir) == 0);
    return 0;
}

static void write_infile(bytes_t *b)
{
    static const char *const fmts[3] = {"f64", "f32", "q"};
    static const char *const keys[4] = {"pitch_min", "pitch_max", "w_rd", "l3"};
    uint8_t head = next(b);
    FILE *f = fopen(infile_path, "wb");
    CHECK(f != NULL);
    if ((head & 3u) == 3u) {
        size_t n = ((size_t)next(b) | ((size_t)next(b) << 8)) % 2048u;
        size_t i;
        for (i = 0; i < n; i++) {
            CHECK(fputc(next(b), f) != EOF);
        }
    } else {
        fprintf(f, "format = %s\nsample_time = 0.01\n", fmts[head & 3u]);
        if (head & 4u) {
            fprintf(f, "speed_signal = generator\ngearbox_ratio = 97\n");
        }
        if (head & 8u) {
            fprintf(f, "platform_pitch_rate = %s\n", (head & 32u) ? "zero" : "ext");
        }
        if (head & 16u) {
            uint8_t k = next(b);
            int v = (int)next(b) - 28;
            fprintf(f, "%s = %d.%d\n", keys[k & 3u], v, (int)(k >> 2) % 10);
        }
    }
    CHECK(fclose(f) == 0);
}

/* The last checkpoint file, corrupted at one byte, optionally re-checksummed. */
static void corrupt_checkpoint(const char *path, bytes_t *b, int resum)
{
    static unsigned char buf[sizeof(dw_instance_t) + 256];
    size_t n, off;
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        return;
    }
    n = fread(buf, 1u, sizeof buf, f);
    (void)fclose(f);
    off = ((size_t)next(b) | ((size_t)next(b) << 8));
    if (off >= 0x8000u && n == 8u + 4u + 4u + 64u + sizeof(dw_instance_t) + 4u) {
        /* an offset into the controller state of the format in use */
        dw_instance_t inst;
        size_t base, len;
        memcpy(&inst, buf + 80, sizeof inst);
        base = inst.fmt == DW_F64 ? offsetof(dw_instance_t, s64)
                                  : (inst.fmt == DW_F32 ? offsetof(dw_instance_t, s32) : offsetof(dw_instance_t, sq));
        len = inst.fmt == DW_F64 ? sizeof inst.s64 : (inst.fmt == DW_F32 ? sizeof inst.s32 : sizeof inst.sq);
        off = 80u + base + (off & 0x7FFFu) % len;
    }
    if (n > 0u) {
        uint8_t x = next(b);
        buf[off % n] ^= x;
        if (trace) {
            fprintf(stderr, "restart file %s: byte %lu of %lu xor 0x%02x%s\n", path, (unsigned long)(off % n),
                    (unsigned long)n, (unsigned)x, resum ? ", checksum redone" : "");
        }
    }
    if (resum && n == 8u + 4u + 4u + 64u + sizeof(dw_instance_t) + 4u) {
        dw_instance_t inst;
        uint32_t sum;
        memcpy(&inst, buf + 80, sizeof inst);
        sum = dw_chkp_sum(&inst);
        memcpy(buf + 80 + sizeof inst, &sum, sizeof sum);
    }
    f = fopen(path, "wb");
    CHECK(f != NULL);
    CHECK(fwrite(buf, 1u, n, f) == n);
    CHECK(fclose(f) == 0);
}

/* The pitch limits of the format in use [deg]. */
static void pitch_limits(const dw_instance_t *in, double *lo, double *hi)
{
    if (in->fmt == DW_F64) {
        *lo = in->p64.pitch_min;
        *hi = in->p64.pitch_max;
    } else if (in->fmt == DW_F32) {
        *lo = (double)in->p32.pitch_min;
        *hi = (double)in->p32.pitch_max;
    } else {
        *lo = dw_ldexp((double)in->pq.pitch_min, -FUZZ_PFRAC_pitch_min);
        *hi = dw_ldexp((double)in->pq.pitch_max, -FUZZ_PFRAC_pitch_max);
    }
}

static void check_outputs(const float *sw, const dw_instance_t *in)
{
    double pitch = (double)sw[44];
    double lo, hi;
    pitch_limits(in, &lo, &hi);
    CHECK(dw_finite(pitch));
    CHECK(pitch >= lo * DW_DEG2RAD - 1e-6);
    CHECK(pitch <= hi * DW_DEG2RAD + 1e-6);
    CHECK(sw[41] == sw[44] && sw[42] == sw[44] && sw[43] == sw[44]);
    CHECK(dw_finite((double)sw[46]) && sw[46] >= 0.0f && sw[46] <= 1e6f);
    CHECK(sw[34] == 1.0f && sw[35] == 0.0f && sw[45] == 0.0f && sw[54] == 0.0f && sw[55] == 0.0f);
    CHECK(sw[64] == 0.0f);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    bytes_t b = {data, size};
    float dt = 0.01f;
    char last_chkp[DW_NAME_MAX + 64];
    double chkp_t = 0.0;
    float chkp_dt = 0.01f;
    size_t in_len = strlen(infile_path);
    size_t out_len = strlen(outname);
    int calls = 0;
    volatile double zero = 0.0;

    memset(dw_table, 0, sizeof dw_table);
    last_chkp[0] = '\0';
    write_infile(&b);
    while (b.n > 0u && calls < 64) {
        uint8_t op = next(&b);
        uint8_t arr = (uint8_t)(op >> 4);
        long n = (arr >= 4u && arr < 8u) ? SIZES[arr & 3u] : 500L;
        float *sw = (float *)calloc((size_t)n, sizeof(float));
        uint8_t dtb = next(&b);
        uint8_t msz = next(&b);
        char *msg = (char *)malloc((size_t)msz + 1u);
        char *inf = (char *)malloc(in_len + 1u);
        char *outn = (char *)malloc(out_len + 1u);
        int fail = 7;
        float status;
        double t;
        dw_instance_t *inst;
        int computes;

        CHECK(sw != NULL && msg != NULL && inf != NULL && outn != NULL);
        memcpy(inf, infile_path, in_len + 1u);
        memcpy(outn, outname, out_len + 1u);
        memset(msg, 'x', (size_t)msz + 1u);
        switch (op & 7u) {
        case 0: status = 0.0f; break;
        case 1: status = 1.0f; break;
        case 2: status = -1.0f; break;
        case 3: status = -8.0f; break;
        case 4: status = -9.0f; break;
        case 5:
            status = -9.0f;
            if (last_chkp[0] != '\0') {
                corrupt_checkpoint(last_chkp, &b, (op & 8u) != 0u);
            }
            break;
        case 6: status = raw_float(&b); break;
        default: status = 1.0f; dtb = (uint8_t)(dtb + 1u); break;
        }
        if (status == 0.0f || (op & 7u) == 7u) {
            dt = (dtb & 0x80u) ? raw_float(&b) : DT_TABLE[dtb & 7u];
        }
        t = (double)calls * 0.01;
        sw[0] = status;
        sw[1] = (float)t;
        sw[2] = dt;
        if (status == -9.0f && (op & 7u) != 6u && last_chkp[0] != '\0') {
            sw[1] = (float)chkp_t; /* the checkpoint's own name */
            sw[2] = chkp_dt;
            dt = chkp_dt;
        }
        {
            int8_t w = (int8_t)next(&b);
            uint8_t pb = next(&b), rb = next(&b);
            float rot = (float)((12.1 + 0.05 * (double)w) * DW_PI / 30.0);
            sw[3] = (float)((double)pb * 0.1 * DW_DEG2RAD);
            sw[19] = (w == -128) ? (float)(zero / zero) : rot * 97.0f;
            sw[20] = rot;
            if (n > 1010L) {
                sw[1010] = (float)(((double)rb - 128.0) * 0.01 * DW_DEG2RAD);
            }
            if (arr >= 12u) {
                sw[3] = raw_float(&b);
                sw[20] = raw_float(&b);
                sw[19] = raw_float(&b);
            }
        }
        sw[9] = 0.0f;
        sw[48] = (float)msz + 1.0f;
        sw[49] = (float)(in_len + ((op & 8u) ? 1u : 0u));
        sw[50] = (float)(out_len + ((op & 8u) ? 1u : 0u));
        if (arr >= 4u && arr < 8u) {
            sw[128] = (float)n;
        } else if (arr >= 8u && arr < 12u) {
            uint8_t v = next(&b); /* a wrong size (1..127), or the true one: never a lie above it */
            sw[128] = v < 128u ? (float)v : (float)n;
        }
        inst = dw_find(infile_path, outname);
        if (status == -8.0f && inst != NULL) {
            if (dw_chkp_name(last_chkp, sizeof last_chkp, outname, (double)sw[1], (double)sw[2]) == 0) {
                chkp_t = (double)sw[1];
                chkp_dt = sw[2];
            } else {
                last_chkp[0] = '\0';
            }
        }
        DISCON(sw, &fail, inf, outn, msg);
        if (trace) { /* FUZZ_DISCON_TRACE=1 <binary> <reproducer>: every call */
            fprintf(stderr, "call %d: status %g, %ld records (record 129 = %g), record 3 = %g, record 49 = %g: "
                    "aviFAIL %d, '%.*s'\n", calls, (double)status, n, (double)sw[128], (double)sw[2],
                    (double)sw[48], fail, (int)msz, msg);
        }
        CHECK(fail == -1 || fail == 0 || fail == 1);
        CHECK(memchr(msg, '\0', (size_t)msz + 1u) != NULL);
        if (fail == -1 && msz > 0u) { /* record 49 = 1: room for the null only */
            CHECK(msg[0] != '\0');
        }
        inst = dw_find(infile_path, outname);
        computes = status == 0.0f || status == 1.0f || status == -8.0f || status == -9.0f;
        if (fail >= 0 && computes) {
            CHECK(inst != NULL);
            check_outputs(sw, inst);
        }
        if (inst != NULL) {
            const char *bad = NULL;
            CHECK(dw_state_check(inst, &bad) == 0);
        }
        free(sw);
        free(msg);
        free(inf);
        free(outn);
        calls++;
    }
    return 0;
}
