/*
 * sanitize_step.c - N steps of the generated FOWT step (one format: -DFUZZ_F64, -DFUZZ_F32 or
 * -DFUZZ_Q) under AddressSanitizer + UndefinedBehaviorSanitizer (any report aborts), with a
 * fraction of bad samples, counting what the state and the outputs do. Built and run by
 * tests/fuzz/sanitize.py (python -m tests.fuzz.sanitize).
 *
 *   sanitize_step_<fmt> STEPS BAD_PER_MILLE SEED [finite]
 *
 * Inputs: the region-3 operating point (rotor speed 12.1 rpm +- 0.6, platform pitch rate
 * +- 0.4 deg/s, blade pitch 14 deg) plus seeded noise; each sample is bad with probability
 * BAD_PER_MILLE / 1000, one input of it (chosen at random) replaced by one of: NaN, +Inf, -Inf,
 * +-1e30, +-(10^6 x its range), just outside its range, the type's extremes (q: INT32_MIN/MAX and
 * raw values far outside the range); with "finite", only the finite ones. Prints one JSON object: steps, bad samples, steps after
 * which the state was non-finite / outside its declared ranges, steps with a non-finite output or
 * a pitch command outside [pitch_min, pitch_max], the first step with a non-finite state, and
 * whether the state is finite at the end.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fowt_hosmc.h"
#include "fuzz_ranges.h"

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#if defined(FUZZ_F64)
#define SFX f64
#define FUZZ_INPUTS FUZZ_INPUTS_F64
#define FUZZ_STATE FUZZ_STATE_F64
#define FMT_NAME "f64"
#elif defined(FUZZ_F32)
#define SFX f32
#define FUZZ_INPUTS FUZZ_INPUTS_F32
#define FUZZ_STATE FUZZ_STATE_F32
#define FMT_NAME "f32"
#else
#define SFX q
#define FUZZ_INPUTS FUZZ_INPUTS_Q
#define FUZZ_STATE FUZZ_STATE_Q
#define FMT_NAME "q"
#endif
#define FN(name) CAT(CAT(fowt_hosmc_, name), CAT(_, SFX))
#define TY(name) CAT(CAT(CAT(fowt_hosmc_, name), CAT(_, SFX)), _t)

static int finite(double x)
{
    return x == x && x <= 1.7976931348623157e308 && x >= -1.7976931348623157e308;
}

#if defined(FUZZ_Q)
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

static uint64_t rng_state;

static uint64_t rnd(void) /* splitmix64 */
{
    uint64_t z = (rng_state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static double uniform(void)
{
    return (double)(rnd() >> 11) * (1.0 / 9007199254740992.0);
}

/* A bad value for an input with range [lo, hi] (physical units). */
static int finite_only;

static double bad_value(double lo, double hi, int *raw_kind)
{
    volatile double zero = 0.0;
    double r = hi - lo;
    *raw_kind = -1;
    switch (finite_only ? 3u + rnd() % 7u : rnd() % 10u) {
    case 0: return zero / zero;
    case 1: return 1.0 / zero;
    case 2: return -1.0 / zero;
    case 3: return 1e30;
    case 4: return -1e30;
    case 5: return hi + 1e6 * r;
    case 6: return lo - 1e6 * r;
    case 7: return hi + 1e-3 * r;
    case 8: *raw_kind = 0; return 0.0; /* the type's largest */
    default: *raw_kind = 1; return 0.0; /* the type's lowest */
    }
}

#if defined(FUZZ_Q)
static int32_t to_input(double v, int frac, int raw_kind)
{
    double y;
    if (raw_kind == 0) {
        return INT32_MAX;
    }
    if (raw_kind == 1) {
        return INT32_MIN;
    }
    if (!finite(v)) { /* a q input cannot carry NaN: its encoder's saturation does */
        return v > 0 ? INT32_MAX : INT32_MIN;
    }
    y = v * pow2(frac);
    return y >= 2147483647.0 ? INT32_MAX : (y <= -2147483648.0 ? INT32_MIN : (int32_t)y);
}
#define STATE_VALUE(s, name, frac) ((double)(s)->name * pow2(-(frac)))
#define OUT_VALUE(o, name, frac) ((double)(o)->name * pow2(-(frac)))
#else
#if defined(FUZZ_F64)
typedef double real_t;
#define REAL_MAX 1.7976931348623157e308
#else
typedef float real_t;
#define REAL_MAX 3.40282347e38
#endif
static real_t to_input(double v, int frac, int raw_kind)
{
    (void)frac;
    if (raw_kind == 0) {
        return (real_t)REAL_MAX;
    }
    if (raw_kind == 1) {
        return (real_t)-REAL_MAX;
    }
    return (real_t)v;
}
#define STATE_VALUE(s, name, frac) ((double)(s)->name)
#define OUT_VALUE(o, name, frac) ((double)(o)->name)
#endif

int main(int argc, char **argv)
{
    static TY(params) p;
    static TY(state) s;
    TY(input) in;
    TY(output) out;
    long steps, bad_pm, k;
    long n_bad = 0, st_nonfinite = 0, st_range = 0, out_bad = 0, first_nonfinite = -1;
    int end_finite = 1;
    static const double centre[3] = {12.1, 0.0, 14.0};
    static const double amp[3] = {0.6, 0.4, 0.0};

    if (argc != 4 && argc != 5) {
        fprintf(stderr, "usage: %s STEPS BAD_PER_MILLE SEED [finite]\n", argv[0]);
        return 2;
    }
    finite_only = argc == 5 && strcmp(argv[4], "finite") == 0;
    steps = strtol(argv[1], NULL, 10);
    bad_pm = strtol(argv[2], NULL, 10);
    rng_state = (uint64_t)strtoull(argv[3], NULL, 10);
    p = CAT(fowt_hosmc_default_params_, SFX);
    if (FN(init)(&p, &s) != FOWT_HOSMC_OK) {
        fprintf(stderr, "init failed\n");
        return 1;
    }
    memset(&in, 0, sizeof in);
    for (k = 0; k < steps; k++) {
        int bad = (long)(rnd() % 1000u) < bad_pm;
        int which = (int)(rnd() % 3u);
        int i = 0;
        int finite_state = 1, in_range_state = 1;
        n_bad += bad;
#define X(name, lo, hi, frac, ctype)                                                             \
        {                                                                                         \
            double v = centre[i] + amp[i] * (0.7 * (double)((k / 200) % 7 - 3) / 3.0 +            \
                                            0.3 * (2.0 * uniform() - 1.0));                       \
            int raw_kind = -1;                                                                    \
            if (bad && which == i) {                                                              \
                v = bad_value(lo, hi, &raw_kind);                                                 \
            }                                                                                     \
            in.name = to_input(v, frac, raw_kind);                                                \
            i++;                                                                                  \
        }
        FUZZ_INPUTS(X)
#undef X
        FN(step)(&p, &s, &in, &out);
#define X(name, lo, hi, frac, ctype)                                                             \
        {                                                                                         \
            double v = STATE_VALUE(&s, name, frac);                                               \
            finite_state = finite_state && finite(v);                                             \
            in_range_state = in_range_state && v >= (lo) - 1e-9 * ((hi) - (lo)) &&                \
                             v <= (hi) + 1e-9 * ((hi) - (lo));                                    \
        }
        FUZZ_STATE(X)
#undef X
        {
            int ok = 1;
#define X(name, lo, hi, frac, ctype) ok = ok && finite(OUT_VALUE(&out, name, frac));
            FUZZ_OUTPUTS(X)
#undef X
#if defined(FUZZ_Q)
            ok = ok && OUT_VALUE(&out, pitch_cmd, FUZZ_OFRAC_pitch_cmd) >= (double)p.pitch_min * pow2(-FUZZ_PFRAC_pitch_min)
                 && OUT_VALUE(&out, pitch_cmd, FUZZ_OFRAC_pitch_cmd) <= (double)p.pitch_max * pow2(-FUZZ_PFRAC_pitch_max);
#else
            ok = ok && out.pitch_cmd >= p.pitch_min && out.pitch_cmd <= p.pitch_max;
#endif
            out_bad += !ok;
        }
        if (!finite_state) {
            st_nonfinite++;
            if (first_nonfinite < 0) {
                first_nonfinite = k;
            }
        }
        st_range += !in_range_state;
        end_finite = finite_state;
    }
    printf("{\"format\": \"" FMT_NAME "\", \"finite_bad_only\": %s, \"steps\": %ld, \"bad_samples\": %ld, \"state_nonfinite_steps\": %ld, "
           "\"state_out_of_range_steps\": %ld, \"output_bad_steps\": %ld, \"first_nonfinite_step\": %ld, "
           "\"state_finite_at_end\": %s}\n", finite_only ? "true" : "false", steps, n_bad, st_nonfinite, st_range, out_bad, first_nonfinite,
           end_finite ? "true" : "false");
    return 0;
}
