/**
 * @file hosmc_rt.h
 * @brief HOSMC runtime kernels: sqrt, cbrt, n-th root and exp in float32/float64, and exact
 *        integer roots and a fixed-point exp. Header-only C99, no libm.
 *
 * Every kernel is built from + - * /, comparisons, integer shifts/masks, bit casts (memcpy)
 * and constants, with fixed iteration counts. With IEEE-754 binary32/binary64 arithmetic,
 * round-to-nearest-even, FLT_EVAL_METHOD == 0, no FMA contraction (-ffp-contract=off) and
 * subnormals enabled (no flush-to-zero / denormals-are-zero), the results are the same bits
 * on every target, and equal to the Python twins in codegen/kernels.py.
 *
 * Includes: <stdint.h>, and <string.h> for memcpy (bit casts only; compilers inline it).
 * Accuracy figures below are measured; see docs/kernels.md for how.
 */
#ifndef HOSMC_RT_H
#define HOSMC_RT_H

#include <stdint.h>
#include <string.h>

/** ABI version of this runtime; generated code checks it with #error. */
#define HOSMC_RT_ABI 3

#if defined(__FLT_EVAL_METHOD__) && (__FLT_EVAL_METHOD__ != 0)
#error "hosmc_rt.h: needs FLT_EVAL_METHOD == 0 (SSE2/VFP arithmetic, not x87)"
#endif
#if defined(__FAST_MATH__)
#error "hosmc_rt.h: must not be compiled with -ffast-math"
#endif

/* Assumptions of the fixed-point kernels: two's complement, arithmetic right shift. */
typedef char hosmc_rt_p_check_asr[((-1 >> 1) == -1 && (INT32_MIN + INT32_MAX) == -1) ? 1 : -1];

/* ---- bit casts ------------------------------------------------------------------------- */

/** Bits of a float (memcpy bit cast). */
static inline uint32_t hosmc_rt_p_bits_f32(float x)
{
    uint32_t u;
    memcpy(&u, &x, sizeof u);
    return u;
}

/** Float from its bits (memcpy bit cast). */
static inline float hosmc_rt_p_from_bits_f32(uint32_t u)
{
    float x;
    memcpy(&x, &u, sizeof x);
    return x;
}

/** Bits of a double (memcpy bit cast). */
static inline uint64_t hosmc_rt_p_bits_f64(double x)
{
    uint64_t u;
    memcpy(&u, &x, sizeof u);
    return u;
}

/** Double from its bits (memcpy bit cast). */
static inline double hosmc_rt_p_from_bits_f64(uint64_t u)
{
    double x;
    memcpy(&x, &u, sizeof x);
    return x;
}

/* ---- abs ------------------------------------------------------------------------------- */

/* |x|: the sign bit cleared (-0 -> +0, NaN stays NaN). GCC/Clang's fabs builtin is that
   operation, expanded inline (VABS.F32, ANDPD; a bit clear without an FPU), never a libm
   call; elsewhere the bit cast. */
/** |x| (sign bit cleared), float32. */
static inline float hosmc_rt_abs_f32(float x)
{
#if defined(__GNUC__)
    return __builtin_fabsf(x);
#else
    return hosmc_rt_p_from_bits_f32(hosmc_rt_p_bits_f32(x) & 0x7fffffffu);
#endif
}

/** |x| (sign bit cleared), float64. */
static inline double hosmc_rt_abs_f64(double x)
{
#if defined(__GNUC__)
    return __builtin_fabs(x);
#else
    return hosmc_rt_p_from_bits_f64(hosmc_rt_p_bits_f64(x) & 0x7fffffffffffffffu);
#endif
}

/* ---- sqrt ------------------------------------------------------------------------------ */

/* Correctly rounded square root of a positive float (a normal one on the portable path; the
   instructions take subnormals and +inf too): IEEE 754 requires the
   hardware square root to round correctly, so VSQRT.F32 (Cortex-M4F/M7, any ARM FPU) and
   SQRTSS (x86 SSE) give the same bits as the integer method below, which is the portable
   path (exact integer root of the 24-bit significand, rounded to nearest; a tie cannot
   occur; HOSMC_RT_PORTABLE_SQRT selects it everywhere, which the tests do). ix: the bits of
   x. */
#if !defined(HOSMC_RT_PORTABLE_SQRT) && defined(__GNUC__) && defined(__ARM_FP) && ((__ARM_FP & 4) != 0)
#define HOSMC_RT_P_HW_SQRT_F32 1
static inline float hosmc_rt_p_sqrt_core_f32(float x, uint32_t ix)
{
    float r;
    (void)ix;
    __asm__("vsqrt.f32 %0, %1" : "=t"(r) : "t"(x));
    return r;
}
#elif !defined(HOSMC_RT_PORTABLE_SQRT) && defined(__GNUC__) && (defined(__x86_64__) || (defined(__i386__) && defined(__SSE__)))
#define HOSMC_RT_P_HW_SQRT_F32 1
static inline float hosmc_rt_p_sqrt_core_f32(float x, uint32_t ix)
{
    float r;
    (void)ix;
    __asm__("sqrtss %1, %0" : "=x"(r) : "x"(x));
    return r;
}
#else
static uint32_t hosmc_rt_isqrt_u64(uint64_t x);
static inline float hosmc_rt_p_sqrt_core_f32(float x, uint32_t ix)
{
    const int32_t e = (int32_t)(ix >> 23) - 150;     /* x = m 2^e, m in [2^23, 2^24) */
    const uint64_t m = (uint64_t)((ix & 0x007fffffu) | 0x00800000u);
    const uint64_t M = (e & 1) != 0 ? m << 23 : m << 24;   /* M 2^(e - 23 or 24), even power */
    uint32_t r = hosmc_rt_isqrt_u64(M);                 /* [2^23, 2^24) */
    (void)x;
    if (M - (uint64_t)r * r > r) {                      /* sqrt(M) > r + 1/2: round up */
        r += 1u;
    }
    /* exponent (e - 23 or 24)/2 + 23 biased; r = 2^24 carries into the exponent */
    return hosmc_rt_p_from_bits_f32(((uint32_t)(((e & 1) != 0 ? e - 23 : e - 24) / 2 + 127 + 23) << 23) +
                                    (r - 0x00800000u));
}
#endif

/**
 * @brief Square root, float32.
 * Domain: x > 0 finite; returns +0 for x <= 0 (incl. -0), for negative x and for NaN;
 * +inf for +inf. Subnormals are scaled by 2^24 first.
 * Algorithm: correctly rounded: VSQRT.F32 / SQRTSS where the target has them (IEEE 754
 * requires them to round correctly), else the exact integer square root of the
 * significand rounded to nearest. Every path gives the same bits.
 * Accuracy: correctly rounded (<= 0.5 ulp).
 */
static inline float hosmc_rt_sqrt_f32(float x)
{
#if defined(HOSMC_RT_P_HW_SQRT_F32)
    /* the instruction rounds subnormals and +inf correctly itself */
    return x > 0.0f ? hosmc_rt_p_sqrt_core_f32(x, 0u) : 0.0f;
#else
    uint32_t ix = hosmc_rt_p_bits_f32(x);
    if (ix - 0x00800000u >= 0x7f000000u) { /* +-0, subnormal, negative, inf, NaN */
        if (!(x > 0.0f)) {
            return 0.0f;
        }
        if (ix >= 0x7f800000u) {
            return x;
        }
        x = x * 0x1p24f;
        return hosmc_rt_p_sqrt_core_f32(x, hosmc_rt_p_bits_f32(x)) * 0x1p-12f;
    }
    return hosmc_rt_p_sqrt_core_f32(x, ix);
#endif
}

/* Correctly rounded square root of a positive double (a normal one on the portable path), as
   the f32 one: SQRTSD (x86 SSE2) or VSQRT.F64 (an ARM FPU with double precision) where the
   target has one (IEEE 754 requires correct rounding), else the portable path
   (HOSMC_RT_PORTABLE_SQRT selects it everywhere, which the tests do): the bit-hack guess and
   4 Heron steps (within 1 ulp), then the exact integer test on the significand picks the
   rounded root among r - 1, r, r + 1. ix: the bits of x. */
#if !defined(HOSMC_RT_PORTABLE_SQRT) && defined(__GNUC__) && defined(__ARM_FP) && ((__ARM_FP & 8) != 0)
#define HOSMC_RT_P_HW_SQRT_F64 1
static inline double hosmc_rt_p_sqrt_core_f64(double x, uint64_t ix)
{
    double r;
    (void)ix;
    __asm__("vsqrt.f64 %P0, %P1" : "=w"(r) : "w"(x));
    return r;
}
#elif !defined(HOSMC_RT_PORTABLE_SQRT) && defined(__GNUC__) && (defined(__x86_64__) || (defined(__i386__) && defined(__SSE2__)))
#define HOSMC_RT_P_HW_SQRT_F64 1
static inline double hosmc_rt_p_sqrt_core_f64(double x, uint64_t ix)
{
    double r;
    (void)ix;
    __asm__("sqrtsd %1, %0" : "=x"(r) : "x"(x));
    return r;
}
#else
static inline double hosmc_rt_p_sqrt_core_f64(double x, uint64_t ix)
{
    const uint32_t e = (uint32_t)(ix >> 52);           /* x = m 2^(e - 1075), m in [2^52, 2^53) */
    const uint64_t m = (ix & 0x000fffffffffffffu) | 0x0010000000000000u;
    const uint64_t M = (e & 1u) != 0u ? m << 52 : m << 53; /* low 64 bits of m 2^(52 or 53) */
    /* sqrt(x) = sqrt(m 2^(52 or 53)) 2^E, the root in [2^52, 2^53): E biased, as a field */
    const uint64_t E = (uint64_t)((e + 1023u - ((e & 1u) != 0u ? 52u : 53u) + 52u) >> 1) << 52;
    uint64_t r, u;
    int i;
    double s = hosmc_rt_p_from_bits_f64(0x1ff76a0000000000u + (ix >> 1));
    s = 0.5 * (s + x / s);
    s = 0.5 * (s + x / s);
    s = 0.5 * (s + x / s);
    s = 0.5 * (s + x / s);
    r = hosmc_rt_p_bits_f64(s) - E + 0x0010000000000000u; /* the root as an integer, +-1 */
    for (i = 0; i < 2; ++i) {
        /* u = M - r^2 + r modulo 2^64 (the true value is small): in [1, 2r] iff r is the root
           rounded to nearest (no tie: M - r^2 = r would make sqrt(M) = r + 1/2) */
        u = M + r - r * r;
        if (u - 1u >= 2u * r) {
            r = u - 1u < 0x8000000000000000u ? r + 1u : r - 1u;
        }
    }
    (void)x;
    return hosmc_rt_p_from_bits_f64(E + r - 0x0010000000000000u); /* r = 2^53 carries */
}
#endif

/**
 * @brief Square root, float64.
 * Domain: x > 0 finite; returns +0 for x <= 0 (incl. -0), for negative x and for NaN;
 * +inf for +inf. Subnormals are scaled by 2^54 first.
 * Algorithm: correctly rounded: SQRTSD / VSQRT.F64 where the target has them, else 4 Heron
 * steps and an exact integer rounding test. Every path gives the same bits.
 * Accuracy: correctly rounded (<= 0.5 ulp).
 */
static inline double hosmc_rt_sqrt_f64(double x)
{
#if defined(HOSMC_RT_P_HW_SQRT_F64)
    /* the instruction rounds subnormals and +inf correctly itself */
    return x > 0.0 ? hosmc_rt_p_sqrt_core_f64(x, 0u) : 0.0;
#else
    uint64_t ix = hosmc_rt_p_bits_f64(x);
    if (ix - 0x0010000000000000u >= 0x7fe0000000000000u) {
        if (!(x > 0.0)) {
            return 0.0;
        }
        if (ix >= 0x7ff0000000000000u) {
            return x;
        }
        x = x * 0x1p54;
        return hosmc_rt_p_sqrt_core_f64(x, hosmc_rt_p_bits_f64(x)) * 0x1p-27;
    }
    return hosmc_rt_p_sqrt_core_f64(x, ix);
#endif
}

/* ---- cbrt ------------------------------------------------------------------------------ */

/* Core for positive normal x: guess ix/3 + B (Kahan), one Newton step (~10 bits), one Halley
   step in correction form (t*t is not exact here: +0.2 ulp, -4 instructions vs rounding t). */
static inline float hosmc_rt_p_cbrt_core_f32(float x, uint32_t ix)
{
    float t, r;
    t = hosmc_rt_p_from_bits_f32(ix / 3u + 709958130u);
    t = t + (x / (t * t) - t) * 0x1.555556p-2f;
    r = x / (t * t);
    r = (r - t) / ((t + t) + r);
    return t + t * r;
}

/**
 * @brief Signed cube root, float32.
 * Domain: every float; cbrt(-x) = -cbrt(x); +-0, +-inf and NaN are returned unchanged;
 * subnormals are scaled by 2^24 first.
 * Algorithm: Kahan's bit guess ix/3 + B, one Newton step, one Halley step in correction
 * form t + t (x/t^2 - t)/(2t + x/t^2) (after FreeBSD's s_cbrt.c).
 * Accuracy: <= 1 ulp (measured over all positive floats; see docs/kernels.md).
 */
static inline float hosmc_rt_cbrt_f32(float x)
{
    uint32_t ix = hosmc_rt_p_bits_f32(x);
    uint32_t sign = ix & 0x80000000u;
    uint32_t ax = ix ^ sign;
    float y;
    if (ax - 0x00800000u >= 0x7f000000u) { /* +-0, subnormal, inf, NaN */
        if (ax == 0u || ax >= 0x7f800000u) {
            return x;
        }
        y = hosmc_rt_p_from_bits_f32(ax) * 0x1p24f;
        y = hosmc_rt_p_cbrt_core_f32(y, hosmc_rt_p_bits_f32(y)) * 0x1p-8f;
    } else {
        y = hosmc_rt_p_cbrt_core_f32(hosmc_rt_p_from_bits_f32(ax), ax);
    }
    return hosmc_rt_p_from_bits_f32(hosmc_rt_p_bits_f32(y) | sign);
}

/* Core for positive normal x: guess from the high word, two Newton steps (~20 bits), round
   to 23 significant bits (t*t exact), one Halley step in correction form. */
static inline double hosmc_rt_p_cbrt_core_f64(double x, uint64_t ix)
{
    double t, r;
    uint32_t hi = (uint32_t)(ix >> 32);
    t = hosmc_rt_p_from_bits_f64((uint64_t)(hi / 3u + 715094163u) << 32);
    t = t + (x / (t * t) - t) * 0x1.5555555555555p-2;
    t = t + (x / (t * t) - t) * 0x1.5555555555555p-2;
    t = hosmc_rt_p_from_bits_f64((hosmc_rt_p_bits_f64(t) + 0x20000000u) &
                                 0xffffffffc0000000u);
    r = x / (t * t);
    r = (r - t) / ((t + t) + r);
    return t + t * r;
}

/**
 * @brief Signed cube root, float64.
 * Domain: every double; cbrt(-x) = -cbrt(x); +-0, +-inf and NaN are returned unchanged;
 * subnormals are scaled by 2^54 first.
 * Algorithm: Kahan's bit guess on the high word, two Newton steps, rounding of t to 23 bits
 * (t*t exact), one Halley step in correction form (after FreeBSD's s_cbrt.c).
 * Accuracy: <= 1 ulp (measured, see docs/kernels.md).
 */
static inline double hosmc_rt_cbrt_f64(double x)
{
    uint64_t ix = hosmc_rt_p_bits_f64(x);
    uint64_t sign = ix & 0x8000000000000000u;
    uint64_t ax = ix ^ sign;
    double y;
    if (ax - 0x0010000000000000u >= 0x7fe0000000000000u) {
        if (ax == 0u || ax >= 0x7ff0000000000000u) {
            return x;
        }
        y = hosmc_rt_p_from_bits_f64(ax) * 0x1p54;
        y = hosmc_rt_p_cbrt_core_f64(y, hosmc_rt_p_bits_f64(y)) * 0x1p-18;
    } else {
        y = hosmc_rt_p_cbrt_core_f64(hosmc_rt_p_from_bits_f64(ax), ax);
    }
    return hosmc_rt_p_from_bits_f64(hosmc_rt_p_bits_f64(y) | sign);
}

/* ---- accumulators --------------------------------------------------------------------- */

/* at -Os one copy, called per weight (inlined five times it is 330 bytes on a Cortex-M4F);
   inlined wherever the compiler optimises for speed */
#if defined(__GNUC__) && defined(__OPTIMIZE_SIZE__)
#define HOSMC_RT_P_SIZE_OUTLINE static __attribute__((noinline, unused))
#else
#define HOSMC_RT_P_SIZE_OUTLINE static inline
#endif

/**
 * @brief One step of a compensated (Kahan) accumulator in place and its projection on [lo, hi]
 *        (lo = -hi, both read once by the caller for all weights): *w += g h with compensation
 *        *c, both updated; returns 1 where a bound was hit (then *c = 0), else 0. The generated
 *        float32 step calls it once per wide state.
 */
HOSMC_RT_P_SIZE_OUTLINE uint32_t hosmc_rt_acc_add_f32(float *w, float *c, float g, float h, float lo, float hi)
{
    const float y = g * h - *c;
    float t = *w + y;
    float tc = (t - *w) - y;
    uint32_t hit = 0u;
    if (t > hi) {
        t = hi;
        tc = 0.0f;
        hit = 1u;
    } else if (t < lo) {
        t = lo;
        tc = 0.0f;
        hit = 1u;
    }
    *w = t;
    *c = tc;
    return hit;
}

/**
 * @brief One step of a plain float64 accumulator in place (no compensation:
 *        codegen.records.COMPENSATED) and its projection on [lo, hi]: *w += g h; returns 1 where
 *        a bound was hit.
 */
static inline uint32_t hosmc_rt_acc_add_f64(double *w, double g, double h, double lo, double hi)
{
    double t = *w + g * h;
    uint32_t hit = 0u;
    if (t > hi) {
        t = hi;
        hit = 1u;
    } else if (t < lo) {
        t = lo;
        hit = 1u;
    }
    *w = t;
    return hit;
}

/* ---- exp ------------------------------------------------------------------------------- */

/* exp(x) = p 2^k with p = exp(r), |r| <= 0.347: shifter rounding, Cody-Waite, polynomial. */
static inline float hosmc_rt_p_exp_core_f32(float x, int32_t *k)
{
    float kf, r, q;
    kf = (x * 0x1.715476p+0f + 0x1.8p23f) - 0x1.8p23f;
    r = (x - kf * 0x1.62e4p-1f) - kf * 0x1.7f7d1cp-20f;
    q = 0x1.555556p-3f + r * (0x1.5554e8p-5f + r * (0x1.1110e0p-7f +
        r * (0x1.6d43d2p-10f + r * 0x1.a1258cp-13f)));
    *k = (int32_t)kf;
    return 1.0f + (r + (r * r) * (0.5f + r * q));
}

/**
 * @brief Exponential, float32.
 * Domain: every float. x < -0x1.5d589ep+6 (= ln FLT_MIN, -87.3365) and NaN give exactly +0
 * (results below FLT_MIN are flushed to 0); x > 0x1.62e42ep+6 (= ln FLT_MAX, 88.7228)
 * saturates to FLT_MAX (also for +inf).
 * Algorithm: k = round(x log2 e) by the 1.5*2^23 shifter, r = x - k ln2 (Cody-Waite, two
 * parts), exp(r) = 1 + (r + r^2 Q(r)), Q degree 5 (Chebyshev fit on |r| <= 0.347),
 * times 2^k built in the exponent field (for x > 88: (p + p) 2^(k-1), as k may be 128).
 * Accuracy: <= 1 ulp (measured over all floats in the domain; see docs/kernels.md).
 */
static inline float hosmc_rt_exp_f32(float x)
{
    int32_t k;
    float p;
    if (!(x >= -0x1.5d589ep+6f)) {
        return 0.0f;
    }
    if (x > 88.0f) { /* rare: saturate, or k = 128 */
        if (x > 0x1.62e42ep+6f) {
            return 0x1.fffffep+127f;
        }
        p = hosmc_rt_p_exp_core_f32(x, &k);
        return (p + p) * hosmc_rt_p_from_bits_f32((uint32_t)(k + 126) << 23);
    }
    p = hosmc_rt_p_exp_core_f32(x, &k);
    return p * hosmc_rt_p_from_bits_f32((uint32_t)(k + 127) << 23);
}

/**
 * @brief Exponential, float32, for arguments the generator proved at most 88 (x <= 0, or an
 * interval below 88, or NaN). Same bits as hosmc_rt_exp_f32 there; without its overflow
 * branch (x > 88), which such an argument never takes. x > 88 is outside the domain.
 */
static inline float hosmc_rt_exp_le0_f32(float x)
{
    int32_t k;
    float p;
#if defined(__ARM_FP) && ((__ARM_FP & 4) != 0)
    /* single-precision FPU: branch-free (the core runs on a harmless argument where the
       result is 0), cheaper than a mispredicted branch on a Cortex-M4F */
    const int in = x >= -0x1.5d589ep+6f; /* false below ln FLT_MIN and for NaN */
    p = hosmc_rt_p_exp_core_f32(in ? x : 0.0f, &k);
    p = p * hosmc_rt_p_from_bits_f32((uint32_t)(k + 127) << 23);
    return in ? p : 0.0f;
#else
    /* elsewhere (soft float above all) the early return saves the core where it underflows */
    if (!(x >= -0x1.5d589ep+6f)) {
        return 0.0f;
    }
    p = hosmc_rt_p_exp_core_f32(x, &k);
    return p * hosmc_rt_p_from_bits_f32((uint32_t)(k + 127) << 23);
#endif
}

/* exp(x) = p 2^k with p = exp(r), |r| <= 0.347 (as the f32 core, degree 12 in total). */
static inline double hosmc_rt_p_exp_core_f64(double x, int32_t *k)
{
    double kf, r, q;
    kf = (x * 0x1.71547652b82fep+0 + 0x1.8p52) - 0x1.8p52;
    r = (x - kf * 0x1.62e42feep-1) - kf * 0x1.a39ef35793c76p-33;
    q = 0x1.5555555555557p-3 +
        r * (0x1.5555555555556p-5 +
        r * (0x1.11111111100b6p-7 +
        r * (0x1.6c16c16c162bfp-10 +
        r * (0x1.a01a01abfc8ddp-13 +
        r * (0x1.a01a01a6e448ep-16 +
        r * (0x1.71de01f07539bp-19 +
        r * (0x1.27e4db3f36203p-22 +
        r * (0x1.af4e70dd7207dp-26 +
        r * 0x1.1f7350a074034p-29))))))));
    *k = (int32_t)kf;
    return 1.0 + (r + (r * r) * (0.5 + r * q));
}

/**
 * @brief Exponential, float64.
 * Domain: every double. x < -0x1.6232bdd7abcd2p+9 (= ln DBL_MIN, -708.396) and NaN give
 * exactly +0 (results below DBL_MIN flushed to 0); x > 0x1.62e42fefa39efp+9 (= ln DBL_MAX,
 * 709.783) saturates to DBL_MAX (also for +inf).
 * Algorithm: as exp_f32 with the 1.5*2^52 shifter and Q of degree 10.
 * Accuracy: <= 1 ulp (measured, see docs/kernels.md).
 */
static inline double hosmc_rt_exp_f64(double x)
{
    int32_t k;
    double p;
    if (!(x >= -0x1.6232bdd7abcd2p+9)) {
        return 0.0;
    }
    if (x > 709.0) { /* rare: saturate, or k = 1024 */
        if (x > 0x1.62e42fefa39efp+9) {
            return 0x1.fffffffffffffp+1023;
        }
        p = hosmc_rt_p_exp_core_f64(x, &k);
        return (p + p) * hosmc_rt_p_from_bits_f64((uint64_t)(k + 1022) << 52);
    }
    p = hosmc_rt_p_exp_core_f64(x, &k);
    return p * hosmc_rt_p_from_bits_f64((uint64_t)(k + 1023) << 52);
}

/**
 * @brief Exponential, float64, for arguments the generator proved at most 709 (x <= 0, or an
 * interval below 709, or NaN). Same bits as hosmc_rt_exp_f64 there; without its overflow
 * branch.
 */
static inline double hosmc_rt_exp_le0_f64(double x)
{
    int32_t k;
    double p;
    if (!(x >= -0x1.6232bdd7abcd2p+9)) {
        return 0.0;
    }
    p = hosmc_rt_p_exp_core_f64(x, &k);
    return p * hosmc_rt_p_from_bits_f64((uint64_t)(k + 1023) << 52);
}

/* ---- exact integer roots --------------------------------------------------------------- */

/* Leading zeros of a non-zero uint64 (CLZ on Cortex-M3/M4 and x86 with GCC/Clang; a
   binary search elsewhere, or everywhere with -DHOSMC_RT_PORTABLE_CLZ: the same value). */
static inline unsigned hosmc_rt_p_clz64(uint64_t x)
{
#if defined(__GNUC__) && !defined(HOSMC_RT_PORTABLE_CLZ)
    return (unsigned)__builtin_clzll(x);
#else
    unsigned n = 0u;
    if (x <= 0x00000000ffffffffu) { n += 32u; x <<= 32; }
    if (x <= 0x0000ffffffffffffu) { n += 16u; x <<= 16; }
    if (x <= 0x00ffffffffffffffu) { n += 8u; x <<= 8; }
    if (x <= 0x0fffffffffffffffu) { n += 4u; x <<= 4; }
    if (x <= 0x3fffffffffffffffu) { n += 2u; x <<= 2; }
    if (x <= 0x7fffffffffffffffu) { n += 1u; }
    return n;
#endif
}

/* Seeds: ceil(sqrt((i + 9) 2^27)) (capped at 65535) and ceil(cbrt((i + 5) 2^26)): upper ends
   of the buckets of the normalised top word. */
static const uint16_t hosmc_rt_p_isqrt_seed[24] = {
    34756u, 36636u, 38424u, 40133u, 41772u, 43348u, 44870u, 46341u, 47768u, 49152u, 50499u, 51811u,
    53091u, 54340u, 55561u, 56756u, 57927u, 59074u, 60199u, 61304u, 62389u, 63455u, 64504u, 65535u};
static const uint16_t hosmc_rt_p_icbrt_seed[28] = {
    695u, 739u, 778u, 813u, 846u, 876u, 904u, 931u, 956u, 980u, 1003u, 1024u, 1045u, 1066u,
    1085u, 1104u, 1122u, 1139u, 1156u, 1173u, 1189u, 1204u, 1220u, 1234u, 1249u, 1263u, 1277u, 1291u};

/* floor(sqrt(t)) for t in [2^30, 2^32): seed (the bucket's upper end), two integer Heron
   steps (each >= floor(sqrt(t)) whatever the start), one exact correction. */
static inline uint32_t hosmc_rt_p_isqrt32(uint32_t t)
{
    uint32_t s = hosmc_rt_p_isqrt_seed[(t >> 27) - 8u];
    s = (s + t / s) >> 1;
    s = (s + t / s) >> 1;
    if (s > 65535u) {
        s = 65535u;
    }
    if (s * s > t) {
        s -= 1u;
    }
    return s;
}

/* n / 3 for n < 98304 (exact: 3 43691 = 2^17 + 1), a multiplication where a compiler
   optimising for size would divide (UDIV: up to 12 cycles on a Cortex-M). */
static inline uint32_t hosmc_rt_p_div3(uint32_t n)
{
    return (n * 43691u) >> 17;
}

/* floor(cbrt(xh)) for xh in [2^28, 2^31): seed, two integer Newton steps, one correction.
   Every iterate is >= 645 (integer Newton from above stays >= the floor of the root), so the
   numerator 2 c + xh / c^2 < 2 1291 + 2^31 / 645^2 < 7800. */
static inline uint32_t hosmc_rt_p_icbrt31(uint32_t xh)
{
    uint32_t c = hosmc_rt_p_icbrt_seed[(xh >> 26) - 4u];
    c = hosmc_rt_p_div3(2u * c + xh / (c * c));
    c = hosmc_rt_p_div3(2u * c + xh / (c * c));
    if (c * c * c > xh) {
        c -= 1u;
    }
    return c;
}

/**
 * @brief floor(sqrt(x)), exact for every uint64_t x.
 * Algorithm: normalise by an even left shift (count leading zeros) so the top word t is in
 * [2^30, 2^32); s = floor(sqrt(t)) from a 24-entry seed and two integer Newton (Heron) steps
 * with 32-bit division, one exact correction; then one Karatsuba step (Zimmermann's
 * SqrtRem) for the low 16 result bits with one 32-bit division and its exact correction;
 * shift back. No 64-bit division (Cortex-M3 has 32-bit UDIV only).
 * Accuracy: exact (0 LSB; tested on squares +-1 at every magnitude and random inputs).
 */
static inline uint32_t hosmc_rt_isqrt_u64(uint64_t x)
{
    unsigned k;
    uint64_t m, n, S;
    uint32_t t, s, r, q, ml;
    int64_t R;
    if (x == 0u) {
        return 0u;
    }
    k = hosmc_rt_p_clz64(x) & ~1u;
    m = x << k;
    t = (uint32_t)(m >> 32);
    ml = (uint32_t)m;
    s = hosmc_rt_p_isqrt32(t);
    r = t - s * s;                                   /* 0 <= r <= 2 s */
    n = ((uint64_t)r << 16) | (ml >> 16);            /* < 2^33 */
    q = (uint32_t)(n >> 1) / s;                      /* floor(n / (2 s)) */
    S = ((uint64_t)s << 16) + q;
    R = (int64_t)((n - (uint64_t)q * (2u * (uint64_t)s)) << 16) + (int64_t)(ml & 0xffffu) -
        (int64_t)((uint64_t)q * q);
    if (R < 0) {
        S -= 1u;
    }
    return (uint32_t)(S >> (k >> 1));
}

/* y^3 in 64 bits for y <= 2642245 (= floor(cbrt(2^64 - 1))). */
static inline uint64_t hosmc_rt_p_cube_u64(uint32_t y)
{
    const uint64_t y2 = (uint64_t)y * y;
    return (uint64_t)(uint32_t)y2 * y + (((uint64_t)(uint32_t)(y2 >> 32) * y) << 32);
}

/**
 * @brief floor(cbrt(x)), exact for every uint64_t x.
 * Algorithm: normalise by a left shift by a multiple of 3 so m is in [2^61, 2^64); the top
 * 31 bits xh = m >> 33 give c = floor(cbrt(xh)) (28-entry seed, two integer Newton steps
 * with 32-bit division, one exact correction); then y = c 2^11 + d - d^2 / (c 2^11), with
 * d = (m - c^3 2^33) / (3 c^2 2^22) (one Newton step and its second-order term, two 32-bit
 * divisions; y is within 1 of the root); an exact final correction by one step each way
 * (64-bit cubes); shift back.
 * No 64-bit division.
 * Accuracy: exact (0 LSB; tested on cubes +-1 at every magnitude and random inputs).
 */
static inline uint32_t hosmc_rt_icbrt_u64(uint64_t x)
{
    unsigned j;
    uint64_t m, R;
    uint32_t xh, c, c2, d, y, Y;
    if (x < 8u) {
        return x == 0u ? 0u : 1u;
    }
    j = (unsigned)hosmc_rt_p_div3(hosmc_rt_p_clz64(x)); /* the shift is 3 j */
    m = x << (3u * j);                               /* top bit at 61, 62 or 63 */
    xh = (uint32_t)(m >> 33);                        /* [2^28, 2^31) */
    c = hosmc_rt_p_icbrt31(xh);
    c2 = c * c;
    R = m - ((uint64_t)(c2 * c) << 33);              /* >= 0 */
    d = (uint32_t)(R >> 24) / ((3u * c2) >> 2);
    Y = c << 11;
    y = Y + d - (d * d + (Y >> 1)) / Y;
    if (y > 2642245u) {
        y = 2642245u;
    }
    if (hosmc_rt_p_cube_u64(y) > m) {
        y -= 1u;
    }
    if (y < 2642245u && hosmc_rt_p_cube_u64(y + 1u) <= m) {
        y += 1u;
    }
    return y >> j;
}

/**
 * @brief floor(x^(1/n)), exact for every uint64_t x, n in 2..16 (n < 2 acts as 2, n > 16
 *        as 16).
 * Algorithm: n = 2, 3 call isqrt/icbrt; otherwise bit-by-bit from the top result bit
 * (ceil(64/n) <= 16 steps), testing c^n <= x as c^(n-1) <= floor(x/c) with a saturating
 * product (two divisions and n-2 multiplications per bit, no overflow).
 * Accuracy: exact (0 LSB).
 */
static inline uint32_t hosmc_rt_iroot_u64(uint64_t x, unsigned n)
{
    uint64_t y = 0u, c, q, q2, p;
    unsigned nb, b, j;
    int fail;
    if (n <= 2u) {
        return hosmc_rt_isqrt_u64(x);
    }
    if (n == 3u) {
        return hosmc_rt_icbrt_u64(x);
    }
    if (n > 16u) {
        n = 16u;
    }
    nb = (64u + n - 1u) / n;
    for (b = nb; b-- > 0u;) {
        c = y | ((uint64_t)1u << b);
        q = x / c;
        q2 = q / c;
        p = c;
        fail = 0;
        for (j = 2u; j < n; ++j) {
            if (p > q2) {
                fail = 1;
            } else {
                p *= c;
            }
        }
        if (!fail && p <= q) {
            y = c;
        }
    }
    return (uint32_t)y;
}

/* ---- fixed-point exp ------------------------------------------------------------------- */

/* (a b + 2^31) >> 32 as the high word of a b plus its bit 31 (the same value; no rounding
   constant for a compiler to fuse into a multiply-accumulate, slower than SMULL on a
   Cortex-M3). */
static inline int32_t hosmc_rt_p_mulhr32(int32_t a, int32_t b)
{
    const int64_t p = (int64_t)a * b;
    return (int32_t)(p >> 32) + (int32_t)((p >> 31) & 1);
}

/**
 * @brief The core of the fixed-point exp: exp(-A / 2^56) = e 2^-(31 + k), for 0 <= A <= 22 2^56.
 * Returns e (Q31, in (0.70, 1.42) 2^31) and k (0..32) in *k.
 * Algorithm: k = round(A / (2^56 ln2)) via a Q28 product; R = A - k ln2 (Q56, |R| <= 0.35)
 * rounded to Q32; exp(-R) by a degree-7 Chebyshev polynomial in Q31 (Horner, each product
 * rounded by add-half-and-shift). The Horner products are 32 x 32 -> 64 bits (the two
 * outermost steps split so that no operand exceeds 32 bits): cheap on a 32-bit core.
 */
static inline uint32_t hosmc_rt_exp_q_m31(int64_t A, int32_t *k)
{
    int64_t p1;
    int32_t kk, r, e, d;
    uint32_t u;
    /* kk = (B C + 2^55) >> 56 with B = A >> 28 < 2^33, C = round(2^28 / ln2): B = Bh 2^32 + Bl,
       and the low word of Bl C cannot carry into bit 56, so kk = (hi(Bl C) + Bh C + 2^23) >> 24
       (one 32 x 32 -> 64 product) */
    const uint64_t B = (uint64_t)(A >> 28);
    kk = (int32_t)(((uint32_t)(((uint64_t)(uint32_t)B * 387270501u) >> 32) +
                    ((B >> 32) != 0u ? 387270501u : 0u) + ((uint32_t)1 << 23)) >> 24); /* 0..32 */
    /* r = (A - kk L + 2^23) >> 24 with L = round(2^56 ln2) = Lh 2^24 + Ll, A = Ah 2^24 + Al:
       r = Ah - kk Lh + ((Al + 2^23 - kk Ll) >> 24) (nested floor division), a value that fits
       in int32 (|R| <= 0.35 2^56), so it is computed modulo 2^32: the same value as the
       64-bit form, with 32-bit multiplications only */
    u = (uint32_t)(A >> 24) - (uint32_t)kk * 2977044471u +
        (uint32_t)(((int32_t)(A & 0xffffff) + ((int32_t)1 << 23) - kk * 13750138) >> 24);
    r = u >= 0x80000000u ? -(int32_t)(~u) - 1 : (int32_t)u;
    e = -427540;
    e = 2995690 + hosmc_rt_p_mulhr32(e, r);
    e = -17895586 + hosmc_rt_p_mulhr32(e, r);
    e = 89477484 + hosmc_rt_p_mulhr32(e, r);
    e = -357913944 + hosmc_rt_p_mulhr32(e, r);
    e = 1073741849 + hosmc_rt_p_mulhr32(e, r);
    d = hosmc_rt_p_mulhr32(e, r); /* next e = -2^31 + d */
    /* e0 = 2^31 + ((-2^31 + d) r + 2^31) >> 32, with -2^31 r = -(r >> 1) 2^32 - (r & 1) 2^31
       split off exactly so that the product stays 32 x 32 bits */
    /* (d r + (r even ? 2^31 : 0)) >> 32: the half carries iff bit 31 of d r is set */
    p1 = (int64_t)d * r;
    *k = kk;
    return 2147483648u - (uint32_t)(r >> 1) + (uint32_t)((int32_t)(p1 >> 32) + ((int32_t)((p1 >> 31) & 1) & ~r));
}

/** e 2^-sh rounded half up, sh >= 1 (e < 2^32: the sum cannot wrap for sh <= 31). */
static inline int32_t hosmc_rt_exp_q_round(uint32_t e, int32_t sh)
{
    if (sh < 32) {
        return (int32_t)((e + ((uint32_t)1 << (sh - 1))) >> sh);
    }
    return (int32_t)(((uint64_t)e + ((uint64_t)1 << (sh - 1))) >> sh);
}

/* Inlined at every call when optimising for speed (GCC/Clang), left to the compiler's choice
   otherwise (one out-of-line copy at -Os). */
#if defined(__GNUC__) && !defined(__OPTIMIZE_SIZE__) && defined(__OPTIMIZE__)
#define HOSMC_RT_P_SPEED_INLINE __attribute__((always_inline))
#else
#define HOSMC_RT_P_SPEED_INLINE
#endif

/** hosmc_rt_exp_q_round(e, k + sh) of (e, k) = hosmc_rt_exp_q_m31(A): exp(-A / 2^56) 2^(31 - sh)
 *  rounded half up (0 <= A <= 22 2^56, sh >= 1 - k). The generated step calls this one with
 *  its formats as literals: one call per exponential, k never leaves registers. */
static inline int32_t hosmc_rt_exp_q_core(int64_t A, int32_t sh) HOSMC_RT_P_SPEED_INLINE;
static inline int32_t hosmc_rt_exp_q_core(int64_t A, int32_t sh)
{
    int32_t k;
    const uint32_t e = hosmc_rt_exp_q_m31(A, &k);
    return hosmc_rt_exp_q_round(e, k + sh);
}

/**
 * @brief round(exp(x / 2^fx) * 2^fy) for x <= 0, integer only.
 * Domain: x <= 0; x > 0 is clamped to 0 (returns 2^fy). fx in 0..30 (larger acts as 30),
 * fy in 1..30 (clamped). Results below 0.5 LSB give 0 (x/2^fx < -22 returns 0 directly).
 * Algorithm: a = -x in Q56, then hosmc_rt_exp_q_m31 (range reduction and polynomial), result
 * (e + half) >> (31 + k - fy). The generated code calls the core itself, with the Q56
 * alignment and 31 - fy as literals.
 * Rounding: add half, arithmetic shift right, everywhere. int64 intermediates, no int128.
 * Accuracy: max |result - exp(x/2^fx) 2^fy| <= 1 LSB (0.94 measured at fy = 30), <= 0.53 LSB
 * for fy <= 26, <= 0.501 for fy <= 20 (measured; see docs/kernels.md).
 */
static inline int32_t hosmc_rt_exp_q(int32_t x, unsigned fx, unsigned fy)
{
    int64_t a;
    int32_t k;
    uint32_t e;
    if (fx > 30u) {
        fx = 30u;
    }
    if (fy < 1u) {
        fy = 1u;
    }
    if (fy > 30u) {
        fy = 30u;
    }
    if (x >= 0) {
        return (int32_t)1 << fy;
    }
    a = -(int64_t)x;
    if (a > ((int64_t)22 << fx)) {
        return 0;
    }
    e = hosmc_rt_exp_q_m31(a << (56u - fx), &k);
    return hosmc_rt_exp_q_round(e, k + 31 - (int32_t)fy);
}

/* ---- n-th root ------------------------------------------------------------------------- */

/**
 * @brief Principal n-th root, float32.
 * Domain: x > 0 finite, n in 2..16 (n < 2 acts as 2, n > 16 as 16); returns +0 for x <= 0
 * and NaN, +inf for +inf. n = 2, 3 use sqrt_f32 / cbrt_f32.
 * Algorithm: x = 2^(qn) y with y in [1, 2^n) (exponent arithmetic), guess
 * t = bits((bits(y) - bits(1))/n + bits(1)), 3 Halley steps in correction form
 * t += 2 t (y - t^n) / ((n+1) t^n + (n-1) y), t^n by binary powering, times 2^q.
 * Accuracy: <= 1.5 ulp for every n (max 1.02 measured at n = 16; see docs/kernels.md).
 */
static inline float hosmc_rt_root_f32(float x, unsigned n)
{
    uint32_t ix;
    int32_t e, q, rem;
    float y, t, p, b, fn1, fm1, d;
    unsigned i, j;
    if (n <= 2u) {
        return hosmc_rt_sqrt_f32(x);
    }
    if (!(x > 0.0f)) {
        return 0.0f;
    }
    if (n == 3u) {
        return hosmc_rt_cbrt_f32(x);
    }
    if (n > 16u) {
        n = 16u;
    }
    ix = hosmc_rt_p_bits_f32(x);
    if (ix >= 0x7f800000u) {
        return x;
    }
    e = -127;
    if (ix < 0x00800000u) {
        x = x * 0x1p32f;
        ix = hosmc_rt_p_bits_f32(x);
        e = -159;
    }
    e += (int32_t)(ix >> 23);
    q = (int32_t)((uint32_t)(e + 1140 * (int32_t)n) / n) - 1140;
    rem = e - q * (int32_t)n;
    y = hosmc_rt_p_from_bits_f32((ix & 0x007fffffu) | ((uint32_t)(rem + 127) << 23));
    t = hosmc_rt_p_from_bits_f32((hosmc_rt_p_bits_f32(y) - 0x3f800000u) / n + 0x3f800000u);
    fn1 = (float)(n + 1u);
    fm1 = (float)(n - 1u);
    for (i = 0u; i < 3u; ++i) {
        p = 1.0f;
        b = t;
        for (j = 0u; j < 5u; ++j) {
            if (n & (1u << j)) {
                p = p * b;
            }
            b = b * b;
        }
        d = y - p;
        t = t + (t * (d + d)) / (fn1 * p + fm1 * y);
    }
    return t * hosmc_rt_p_from_bits_f32((uint32_t)(q + 127) << 23);
}

/**
 * @brief Principal n-th root, float64.
 * Domain: as root_f32 (subnormals scaled by 2^64). n = 2, 3 use sqrt_f64 / cbrt_f64.
 * Algorithm: as root_f32 with 4 Halley steps.
 * Accuracy: <= 1.5 ulp for every n (max 1.02 measured at n = 16; see docs/kernels.md).
 */
static inline double hosmc_rt_root_f64(double x, unsigned n)
{
    uint64_t ix;
    int32_t e, q, rem;
    double y, t, p, b, fn1, fm1, d;
    unsigned i, j;
    if (n <= 2u) {
        return hosmc_rt_sqrt_f64(x);
    }
    if (!(x > 0.0)) {
        return 0.0;
    }
    if (n == 3u) {
        return hosmc_rt_cbrt_f64(x);
    }
    if (n > 16u) {
        n = 16u;
    }
    ix = hosmc_rt_p_bits_f64(x);
    if (ix >= 0x7ff0000000000000u) {
        return x;
    }
    e = -1023;
    if (ix < 0x0010000000000000u) {
        x = x * 0x1p64;
        ix = hosmc_rt_p_bits_f64(x);
        e = -1087;
    }
    e += (int32_t)(ix >> 52);
    q = (int32_t)((uint32_t)(e + 1140 * (int32_t)n) / n) - 1140;
    rem = e - q * (int32_t)n;
    y = hosmc_rt_p_from_bits_f64((ix & 0x000fffffffffffffu) | ((uint64_t)(rem + 1023) << 52));
    t = hosmc_rt_p_from_bits_f64((hosmc_rt_p_bits_f64(y) - 0x3ff0000000000000u) / n +
                                 0x3ff0000000000000u);
    fn1 = (double)(n + 1u);
    fm1 = (double)(n - 1u);
    for (i = 0u; i < 4u; ++i) {
        p = 1.0;
        b = t;
        for (j = 0u; j < 5u; ++j) {
            if (n & (1u << j)) {
                p = p * b;
            }
            b = b * b;
        }
        d = y - p;
        t = t + (t * (d + d)) / (fn1 * p + fm1 * y);
    }
    return t * hosmc_rt_p_from_bits_f64((uint64_t)(q + 1023) << 52);
}

#endif /* HOSMC_RT_H */
