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
#define HOSMC_RT_ABI 1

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

/* ---- sqrt ------------------------------------------------------------------------------ */

/* Core for positive normal x: bit-hack guess (rel. error < 3.5 %), 3 Heron steps. */
static inline float hosmc_rt_p_sqrt_core_f32(float x, uint32_t ix)
{
    float s = hosmc_rt_p_from_bits_f32(0x1fbb5000u + (ix >> 1));
    s = 0.5f * (s + x / s);
    s = 0.5f * (s + x / s);
    s = 0.5f * (s + x / s);
    return s;
}

/**
 * @brief Square root, float32.
 * Domain: x > 0 finite; returns +0 for x <= 0 (incl. -0), for negative x and for NaN;
 * +inf for +inf. Subnormals are scaled by 2^24 first.
 * Algorithm: guess (ix >> 1) + magic, 3 Heron steps s = (s + x/s)/2 (divisions).
 * Accuracy: <= 1 ulp (measured over all positive floats; see docs/kernels.md).
 */
static inline float hosmc_rt_sqrt_f32(float x)
{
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
}

/* Core for positive normal x: bit-hack guess, 4 Heron steps. */
static inline double hosmc_rt_p_sqrt_core_f64(double x, uint64_t ix)
{
    double s = hosmc_rt_p_from_bits_f64(0x1ff76a0000000000u + (ix >> 1));
    s = 0.5 * (s + x / s);
    s = 0.5 * (s + x / s);
    s = 0.5 * (s + x / s);
    s = 0.5 * (s + x / s);
    return s;
}

/**
 * @brief Square root, float64.
 * Domain: x > 0 finite; returns +0 for x <= 0 (incl. -0), for negative x and for NaN;
 * +inf for +inf. Subnormals are scaled by 2^54 first.
 * Algorithm: guess (ix >> 1) + magic, 4 Heron steps s = (s + x/s)/2 (divisions).
 * Accuracy: <= 1 ulp (measured, see docs/kernels.md).
 */
static inline double hosmc_rt_sqrt_f64(double x)
{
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

/* ---- exact integer roots --------------------------------------------------------------- */

/**
 * @brief floor(sqrt(x)), exact for every uint64_t x.
 * Algorithm: digit-by-digit (two bits per step), 32 fixed steps, no multiply, no divide.
 * Accuracy: exact (0 LSB; tested on squares +-1 at every magnitude and random inputs).
 */
static inline uint32_t hosmc_rt_isqrt_u64(uint64_t x)
{
    uint64_t r = 0u, bit = (uint64_t)1u << 62, t;
    int i;
    for (i = 0; i < 32; ++i) {
        t = r + bit;
        if (x >= t) {
            x -= t;
            r = (r >> 1) + bit;
        } else {
            r >>= 1;
        }
        bit >>= 2;
    }
    return (uint32_t)r;
}

/**
 * @brief floor(cbrt(x)), exact for every uint64_t x.
 * Algorithm: digit-by-digit (three bits per step, Hacker's Delight icbrt64), 22 fixed steps.
 * Accuracy: exact (0 LSB; tested on cubes +-1 at every magnitude and random inputs).
 */
static inline uint32_t hosmc_rt_icbrt_u64(uint64_t x)
{
    uint64_t y = 0u, b;
    int s;
    for (s = 63; s >= 0; s -= 3) {
        y = 2u * y;
        b = 3u * y * (y + 1u) + 1u;
        if ((x >> s) >= b) {
            x -= b << s;
            y += 1u;
        }
    }
    return (uint32_t)y;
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

/**
 * @brief round(exp(x / 2^fx) * 2^fy) for x <= 0, integer only.
 * Domain: x <= 0; x > 0 is clamped to 0 (returns 2^fy). fx in 0..30 (larger acts as 30),
 * fy in 1..30 (clamped). Results below 0.5 LSB give 0 (x/2^fx < -22 returns 0 directly).
 * Algorithm: a = -x in Q56; k = round(a / ln2) via a Q28 product; R = a - k ln2 (Q56,
 * |R| <= 0.35) rounded to Q32; exp(-R) by a degree-7 Chebyshev polynomial in Q31 (Horner,
 * int64 products, each rounded by add-half-and-shift); result (e + half) >> (31 + k - fy).
 * Rounding: add half, arithmetic shift right, everywhere. int64 intermediates, no int128.
 * Accuracy: max |result - exp(x/2^fx) 2^fy| <= 1 LSB (0.94 measured at fy = 30), <= 0.53 LSB
 * for fy <= 26, <= 0.501 for fy <= 20 (measured; see docs/kernels.md).
 */
static inline int32_t hosmc_rt_exp_q(int32_t x, unsigned fx, unsigned fy)
{
    int64_t a, A, k, R, r, e;
    unsigned sh;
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
    A = a << (56u - fx);
    k = ((A >> 28) * 387270501 + ((int64_t)1 << 55)) >> 56;
    R = A - k * 49946518145322874;
    r = (R + ((int64_t)1 << 23)) >> 24;
    e = -427540;
    e = 2995690 + ((e * r + ((int64_t)1 << 31)) >> 32);
    e = -17895586 + ((e * r + ((int64_t)1 << 31)) >> 32);
    e = 89477484 + ((e * r + ((int64_t)1 << 31)) >> 32);
    e = -357913944 + ((e * r + ((int64_t)1 << 31)) >> 32);
    e = 1073741849 + ((e * r + ((int64_t)1 << 31)) >> 32);
    e = -2147483648 + ((e * r + ((int64_t)1 << 31)) >> 32);
    e = 2147483648 + ((e * r + ((int64_t)1 << 31)) >> 32);
    sh = 31u + (unsigned)k - fy;
    return (int32_t)((e + ((int64_t)1 << (sh - 1u))) >> sh);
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
