/*
 * fuzz_step.c - libFuzzer harness: the generated FOWT controller step (generated_c/fowt_r2_implicit),
 * one binary per format: -DFUZZ_F64, -DFUZZ_F32 or -DFUZZ_Q (tests/fuzz/run.py: step_f64,
 * step_f32, step_q). The declared ranges of every input, output and state field come from the
 * spec (fuzz_ranges.h, written by run.py from generated_c/fowt_r2_implicit/fowt_hosmc_spec.json).
 *
 * Input: byte 0 (the mode):
 *   bit 0: restore a state from the next sizeof(state) bytes, else init the default parameters;
 *          the restored bytes are projected into the declared state ranges (a non-finite value
 *          becomes the range's low end, any other is clamped), unless bit 1 is set and the
 *          generated code has <p>_check_state_<t> (FUZZ_HAVE_CHECK_STATE, from run.py): then
 *          the raw bytes go to check_state and a state it refuses ends the input;
 * Then steps, while bytes remain: a header byte h, then per input i (rotor speed, platform pitch
 * rate, blade pitch) by (h >> 2i) & 3:
 *   0: in its declared range, lo + (hi - lo) * u16 / 65535 (2 bytes);
 *   1: raw bytes of the C type (8 / 4 / 4 bytes): NaN, Inf, huge, any integer;
 *   2: a special value from 1 byte: NaN, +-Inf, +-huge, +-(10^6 x range), 0, -0, range ends,
 *      just outside them, the type's extremes;
 *   3: the previous sample of that input again.
 * Invariants (checked after every step):
 *   - flags holds only bits the header defines;
 *   - every output is finite and inside its declared range (float rounding: 1e-9 relative);
 *     pitch_cmd inside [pitch_min, pitch_max];
 *   - every state field is finite and inside its declared range.
 * The "clean" tier (every input since init or restore finite and inside its declared range) is
 * checked in every format. After a non-finite or out-of-range input the same invariants hold
 * only if the step validates its inputs: the fixed-point step clamps them (always checked); a
 * float step without input validation (no FOWT_HOSMC_FLAG_IN_BAD in the header: issue 12 item 1,
 * a NaN poisons the state) skips them, says so once at start-up (a "SKIP:" line that run.py
 * reports), and the check turns on by itself when the header defines the flag.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "fowt_hosmc.h"
#include "fuzz_ranges.h"

#define CHECK(c) do { if (!(c)) { __builtin_trap(); } } while (0)
#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)

#if defined(FUZZ_F64)
#define SFX f64
typedef double real_t;
#define FUZZ_INPUTS FUZZ_INPUTS_F64
#define FUZZ_STATE FUZZ_STATE_F64
#define FMT_NAME "f64"
#elif defined(FUZZ_F32)
#define SFX f32
typedef float real_t;
#define FUZZ_INPUTS FUZZ_INPUTS_F32
#define FUZZ_STATE FUZZ_STATE_F32
#define FMT_NAME "f32"
#elif defined(FUZZ_Q)
#define SFX q
#define FUZZ_INPUTS FUZZ_INPUTS_Q
#define FUZZ_STATE FUZZ_STATE_Q
#define FMT_NAME "q"
#else
#error "define FUZZ_F64, FUZZ_F32 or FUZZ_Q"
#endif

#define FN(name) CAT(CAT(fowt_hosmc_, name), CAT(_, SFX))
#define TY(name) CAT(CAT(CAT(fowt_hosmc_, name), CAT(_, SFX)), _t)

typedef TY(params) params_t;
typedef TY(state) state_t;
typedef TY(input) input_t;
typedef TY(output) output_t;
#define DEFAULT_PARAMS CAT(fowt_hosmc_default_params_, SFX)

#if defined(FUZZ_Q) || defined(FOWT_HOSMC_FLAG_IN_BAD)
#define FUZZ_VALIDATES_INPUTS 1
#else
#define FUZZ_VALIDATES_INPUTS 0
#endif

#define RTOL 1e-9

static int finite(double x)
{
    return x == x && x <= 1.7976931348623157e308 && x >= -1.7976931348623157e308;
}

#if defined(FUZZ_Q)
/* 2^e for |e| < 1100, exact, no libm */
static double pow2(int e)
{
    double v = 1.0;
    for (; e > 0; e--) {
        v *= 2.0;
    }
    for (; e < 0; e++) {
        v *= 0.5;
    }
    return v;
}
#endif

static int in_range(double v, double lo, double hi)
{
    double tol = RTOL * ((hi - lo) + (lo < 0 ? -lo : lo) + (hi < 0 ? -hi : hi));
    return finite(v) && v >= lo - tol && v <= hi + tol;
}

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

static void take(bytes_t *b, void *dst, size_t n)
{
    uint8_t *d = (uint8_t *)dst;
    size_t i;
    for (i = 0; i < n; i++) {
        d[i] = next(b);
    }
}

/* ---------------------------------------------------------------- field access */

#if defined(FUZZ_Q)
#define STATE_VALUE(s, name, frac) ((double)(s)->name * pow2(-(frac)))
#define OUT_VALUE(o, name, frac) ((double)(o)->name * pow2(-(frac)))
#else
#define STATE_VALUE(s, name, frac) ((double)(s)->name)
#define OUT_VALUE(o, name, frac) ((double)(o)->name)
#endif

static void check_state(const state_t *s)
{
#define X(name, lo, hi, frac, ctype) CHECK(in_range(STATE_VALUE(s, name, frac), lo, hi));
    FUZZ_STATE(X)
#undef X
}

static void check_outputs(const params_t *p, const output_t *o)
{
    CHECK((o->flags & ~(uint32_t)(FUZZ_ALL_FLAGS)) == 0u);
#define X(name, lo, hi, frac, ctype) CHECK(in_range(OUT_VALUE(o, name, frac), lo, hi));
    FUZZ_OUTPUTS(X)
#undef X
#if defined(FUZZ_Q)
    CHECK(OUT_VALUE(o, pitch_cmd, FUZZ_OFRAC_pitch_cmd) >= (double)p->pitch_min * pow2(-FUZZ_PFRAC_pitch_min));
    CHECK(OUT_VALUE(o, pitch_cmd, FUZZ_OFRAC_pitch_cmd) <= (double)p->pitch_max * pow2(-FUZZ_PFRAC_pitch_max));
#else
    CHECK(o->pitch_cmd >= p->pitch_min && o->pitch_cmd <= p->pitch_max);
#endif
}

/* A restored state: each field clamped into its declared range (non-finite: the low end). */
static void project_state(state_t *s)
{
#if defined(FUZZ_Q)
#define X(name, lo, hi, frac, ctype)                                            \
    do {                                                                        \
        double l_ = (lo) * pow2(frac), h_ = (hi) * pow2(frac);                  \
        if ((double)s->name < l_) {                                             \
            s->name = (ctype)l_;                                                \
        } else if ((double)s->name > h_) {                                      \
            s->name = (ctype)h_;                                                \
        }                                                                       \
    } while (0);
    FUZZ_STATE(X)
#undef X
#else
#define X(name, lo, hi, frac, ctype)                                            \
    do {                                                                        \
        double v_ = (double)s->name;                                            \
        if (!finite(v_) || v_ < (lo)) {                                         \
            s->name = (ctype)(lo);                                              \
        } else if (v_ > (hi)) {                                                 \
            s->name = (ctype)(hi);                                              \
        }                                                                       \
    } while (0);
    FUZZ_STATE(X)
#undef X
#endif
}

/* ---------------------------------------------------------------- inputs */

/* The sample of input (lo, hi, frac) by encoding k; *clean = 0 when it is not finite or
 * outside [lo, hi]. */
#if defined(FUZZ_Q)
typedef int32_t sample_t;
static sample_t sample(bytes_t *b, int k, double lo, double hi, int frac, sample_t prev)
{
    double scale = pow2(frac);
    switch (k) {
    case 0: {
        uint32_t u = (uint32_t)next(b) | ((uint32_t)next(b) << 8);
        double v = lo + (hi - lo) * (double)u / 65535.0;
        return (sample_t)(v * scale);
    }
    case 1: {
        uint32_t u = 0u;
        take(b, &u, sizeof u);
        return (sample_t)(int64_t)(u <= 0x7FFFFFFFu ? (int64_t)u : (int64_t)u - 4294967296LL);
    }
    case 2: {
        static const double spec[] = {0.0, -1.0, 1.0, -1e6, 1e6};
        uint8_t c = next(b);
        switch (c % 10u) {
        case 0: return INT32_MIN;
        case 1: return INT32_MAX;
        case 2: return (sample_t)(lo * scale);
        case 3: return (sample_t)(hi * scale);
        case 4: return (sample_t)(lo * scale) - 1;
        case 5: return (sample_t)(hi * scale) + 1;
        default: {
            double v = spec[c % 5u] * (hi - lo) * scale;
            return v >= 2147483647.0 ? INT32_MAX : (v <= -2147483648.0 ? INT32_MIN : (sample_t)v);
        }
        }
    }
    default:
        return prev;
    }
}
static int sample_clean(sample_t v, double lo, double hi, int frac)
{
    double x = (double)v * pow2(-frac);
    return x >= lo && x <= hi;
}
#else
typedef real_t sample_t;
static sample_t sample(bytes_t *b, int k, double lo, double hi, int frac, sample_t prev)
{
    (void)frac;
    switch (k) {
    case 0: {
        uint32_t u = (uint32_t)next(b) | ((uint32_t)next(b) << 8);
        return (sample_t)(lo + (hi - lo) * (double)u / 65535.0);
    }
    case 1: {
        sample_t v;
        take(b, &v, sizeof v);
        return v;
    }
    case 2: {
        volatile double zero = 0.0;
        uint8_t c = next(b);
        double r = hi - lo;
        switch (c % 14u) {
        case 0: return (sample_t)(zero / zero);
        case 1: return (sample_t)(1.0 / zero);
        case 2: return (sample_t)(-1.0 / zero);
#if defined(FUZZ_F64)
        case 3: return 1.7976931348623157e308;
        case 4: return -1.7976931348623157e308;
        case 5: return 4.9406564584124654e-324;
#else
        case 3: return 3.40282347e38f;
        case 4: return -3.40282347e38f;
        case 5: return 1.40129846e-45f;
#endif
        case 6: return (sample_t)(1e6 * r);
        case 7: return (sample_t)(-1e6 * r);
        case 8: return (sample_t)0.0;
        case 9: return (sample_t)(-zero);
        case 10: return (sample_t)lo;
        case 11: return (sample_t)hi;
        case 12: return (sample_t)(lo - 1e-3 * r);
        default: return (sample_t)(hi + 1e-3 * r);
        }
    }
    default:
        return prev;
    }
}
static int sample_clean(sample_t v, double lo, double hi, int frac)
{
    (void)frac;
    return finite((double)v) && (double)v >= lo && (double)v <= hi;
}
#endif

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    if (!FUZZ_VALIDATES_INPUTS) {
        fprintf(stderr, "SKIP: step_" FMT_NAME ": after a non-finite or out-of-range input the invariants (state "
                "finite and in range, outputs finite and in range) are not checked: the generated step has no "
                "input validation (FOWT_HOSMC_FLAG_IN_BAD not defined; issue 12 item 1, a NaN poisons the "
                "state); checked on every clean input sequence\n");
    }
#if !defined(FUZZ_HAVE_CHECK_STATE)
    fprintf(stderr, "SKIP: step_" FMT_NAME ": a raw restored state is projected into the declared ranges before "
            "it runs: the generated code has no fowt_hosmc_check_state_" FMT_NAME " (issue 12 item 2)\n");
#endif
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static params_t p;
    static state_t s;
    input_t in;
    output_t out;
    bytes_t b = {data, size};
    uint8_t mode = next(&b);
    int clean = 1;

    p = DEFAULT_PARAMS;
    CHECK(FN(init)(&p, &s) == FOWT_HOSMC_OK);
    if (mode & 1u) {
        take(&b, &s, sizeof s);
#if defined(FUZZ_HAVE_CHECK_STATE)
        if (mode & 2u) {
            if (FN(check_state)(&p, &s) != 0) {
                return 0; /* refused: nothing runs on it */
            }
        } else {
            project_state(&s);
        }
#else
        project_state(&s);
#endif
        check_state(&s);
    }
    memset(&in, 0, sizeof in);
    while (b.n > 0u) {
        uint8_t h = next(&b);
        int i = 0;
#define X(name, lo, hi, frac, ctype)                                            \
        in.name = sample(&b, (h >> (2 * i)) & 3, lo, hi, frac, in.name);       \
        clean = clean && sample_clean(in.name, lo, hi, frac);                   \
        i++;
        FUZZ_INPUTS(X)
#undef X
        (void)i;
        FN(step)(&p, &s, &in, &out);
        if (clean || FUZZ_VALIDATES_INPUTS) {
            check_outputs(&p, &out);
            check_state(&s);
        }
    }
    return 0;
}
