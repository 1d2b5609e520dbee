/*
 * hosmc_q.h - fixed-point arithmetic of the generated controllers (hand-written runtime,
 * copied verbatim into the generated output; its Python twin is codegen/fixedpoint.py).
 *
 * Conventions: values are int32_t with a per-variable number of fraction bits f (value =
 * raw / 2^f); products and alignments use int64_t; one rounding rule everywhere: add half,
 * then arithmetic shift right (round half up); every narrowing to int32_t saturates with a
 * range check and sets HOSMC_Q_FLAG_SAT in *flags. Shift amounts are generation-time
 * constants chosen by the range analysis, so no shift exceeds 62 bits.
 *
 * The generated step prints its shifts and roundings as constant expressions and calls the
 * helpers below only for what needs them: hosmc_q_sat / hosmc_q_sat_up where codegen.qbounds
 * cannot prove that a narrowing fits, hosmc_q_bound_up for a clamp bound that can exceed the
 * clamped value's format, hosmc_q_clamp, hosmc_q_sgn, hosmc_q_acc_clamp (no run-time shift
 * count in any of them). The shift-count helpers (hosmc_q_rescale, _add, ...)
 * remain for hand-written callers and for the rare silent bound that needs them.
 */
#ifndef HOSMC_Q_H
#define HOSMC_Q_H

#include <stdint.h>
#include "hosmc_rt.h"

#define HOSMC_Q_ABI 2
#define HOSMC_Q_FLAG_SAT (1u << 31) /**< a fixed-point narrowing saturated */

/* What the code assumes: two's complement and arithmetic right shift of negative values. */
typedef char hosmc_q_assert_twos_complement[(-1 == ~0) ? 1 : -1];
typedef char hosmc_q_assert_arith_shift[((-8 >> 1) == -4) ? 1 : -1];
typedef char hosmc_q_assert_int64_shift[(((int64_t)-8 >> 1) == -4) ? 1 : -1];

/** Saturate an int64 to int32, flagging when it had to. */
static inline int32_t hosmc_q_sat(int64_t v, uint32_t *flags)
{
    if (v > (int64_t)INT32_MAX) { *flags |= HOSMC_Q_FLAG_SAT; return INT32_MAX; }
    if (v < (int64_t)INT32_MIN) { *flags |= HOSMC_Q_FLAG_SAT; return INT32_MIN; }
    return (int32_t)v;
}

/** Narrow v * mul (mul = 2^k, k >= 1) to int32 with saturation; the range check |v| < lim =
 *  2^(31-k) precedes the multiplication, so it cannot overflow. */
static inline int32_t hosmc_q_sat_up(int64_t v, int64_t lim, int64_t mul, uint32_t *flags)
{
    if (v >= lim) { *flags |= HOSMC_Q_FLAG_SAT; return INT32_MAX; }
    if (v < -lim) { *flags |= HOSMC_Q_FLAG_SAT; return INT32_MIN; }
    return (int32_t)(v * mul);
}

/** Accumulator projection: v clamped to [-lim, lim] (int64, one format), flagging bit. */
static inline int64_t hosmc_q_acc_clamp(int64_t v, int64_t lim, uint32_t bit, uint32_t *flags)
{
    if (v > lim) { *flags |= bit; return lim; }
    if (v < -lim) { *flags |= bit; return -lim; }
    return v;
}

/** v * 2^-sh with round half up for sh > 0; v * 2^-sh exactly for sh <= 0 (|sh| <= 62,
 *  caller guarantees no int64 overflow: the range analysis bounds v). */
static inline int64_t hosmc_q_shift64(int64_t v, int sh)
{
    if (sh > 0) { return (v + ((int64_t)1 << (sh - 1))) >> sh; }
    if (sh < 0) { return v * ((int64_t)1 << (-sh)); }
    return v;
}

/** Narrow v * 2^-sh to int32 with saturation; for sh < 0 the range check precedes the shift. */
static inline int32_t hosmc_q_rescale(int64_t v, int sh, uint32_t *flags)
{
    if (sh < 0) {
        const int64_t lim = (int64_t)1 << (31 + sh > 0 ? 31 + sh : 0);
        if (31 + sh <= 0) { if (v != 0) { *flags |= HOSMC_Q_FLAG_SAT; return v > 0 ? INT32_MAX : INT32_MIN; } return 0; }
        if (v >= lim) { *flags |= HOSMC_Q_FLAG_SAT; return INT32_MAX; }
        if (v < -lim) { *flags |= HOSMC_Q_FLAG_SAT; return INT32_MIN; }
    }
    return hosmc_q_sat(hosmc_q_shift64(v, sh), flags);
}

/** a * 2^(fy-fa) + b * 2^(fy-fb), each aligned to the common format 2^-sa, 2^-sb first. */
static inline int32_t hosmc_q_add(int32_t a, int sa, int32_t b, int sb, int sh, uint32_t *flags)
{
    return hosmc_q_rescale(hosmc_q_shift64((int64_t)a, sa) + hosmc_q_shift64((int64_t)b, sb), sh, flags);
}

static inline int32_t hosmc_q_sub(int32_t a, int sa, int32_t b, int sb, int sh, uint32_t *flags)
{
    return hosmc_q_rescale(hosmc_q_shift64((int64_t)a, sa) - hosmc_q_shift64((int64_t)b, sb), sh, flags);
}

/** (a * b) * 2^-sh, the int64 product rounded once. */
static inline int32_t hosmc_q_mul(int32_t a, int32_t b, int sh, uint32_t *flags)
{
    return hosmc_q_rescale((int64_t)a * (int64_t)b, sh, flags);
}

static inline int32_t hosmc_q_neg(int32_t a, int sh, uint32_t *flags)
{
    return hosmc_q_rescale(-(int64_t)a, sh, flags);
}

static inline int32_t hosmc_q_abs(int32_t a, int sh, uint32_t *flags)
{
    return hosmc_q_rescale(a < 0 ? -(int64_t)a : (int64_t)a, sh, flags);
}

/** sgn(a) as +-one or 0 (one = 2^f of the result). */
static inline int32_t hosmc_q_sgn(int32_t a, int32_t one)
{
    return a > 0 ? one : (a < 0 ? -one : 0);
}

/** Shift a non-negative int64 left (sh >= 0) or right (sh < 0, floor) into a uint64; a left
 *  shift that would lose bits saturates at UINT64_MAX (defined for every sh: no wrap, no
 *  shift by 64 or more). */
static inline uint64_t hosmc_q_upshift(int64_t x, int sh)
{
    if (sh < 0) { return sh <= -63 ? 0u : (uint64_t)(x >> (-sh)); }
    if (x == 0) { return 0u; }
    if (sh >= 64 || (uint64_t)x > (UINT64_MAX >> sh)) { return UINT64_MAX; }
    return (uint64_t)x << sh;
}

/* The roots below are exact while 2^n |a| 2^s < 2^64 (every int32 a: s <= 31 for sqrt, s <= 30
 * for cbrt, INT32_MIN included since 2^64 is no cube); beyond, the argument saturates at
 * UINT64_MAX (hosmc_q_upshift) and so does the result: INT32_MAX for sqrt, the root of 2^64 for
 * the others. The generator's layouts keep every root argument below 2^64 (codegen.qbounds). */

/** sqrt of a >= 0 (negative -> 0): round(sqrt(a * 2^s)) with s = 2 f_y - f_x, computed
 *  exactly as (isqrt(4 a 2^s) + 1) / 2. */
static inline int32_t hosmc_q_sqrt(int32_t a, int s)
{
    uint64_t r;
    if (a <= 0) { return 0; }
    r = ((uint64_t)hosmc_rt_isqrt_u64(hosmc_q_upshift((int64_t)a, s + 2)) + 1u) >> 1;
    return r > (uint64_t)INT32_MAX ? INT32_MAX : (int32_t)r;
}

/** Signed cube root: sgn(a) round(cbrt(|a| 2^s)), s = 3 f_y - f_x, via icbrt(8 |a| 2^s). */
static inline int32_t hosmc_q_cbrt(int32_t a, int s)
{
    const int64_t m = a < 0 ? -(int64_t)a : (int64_t)a;
    const int32_t r = (int32_t)((hosmc_rt_icbrt_u64(hosmc_q_upshift(m, s + 3)) + 1u) >> 1);
    return a < 0 ? -r : r;
}

/** n-th root of a >= 0 (negative -> 0): round((a 2^s)^(1/n)), s = n f_y - f_x. */
static inline int32_t hosmc_q_root(int32_t a, unsigned n, int s)
{
    if (a <= 0) { return 0; }
    return (int32_t)((hosmc_rt_iroot_u64(hosmc_q_upshift((int64_t)a, s + (int)n), n) + 1u) >> 1);
}

/** A clamp bound moved into the clamped value's format: saturated, never flagged (a bound
 *  beyond the format's range simply never binds). */
static inline int32_t hosmc_q_bound(int32_t v, int sh)
{
    uint32_t scratch = 0u;
    return hosmc_q_rescale((int64_t)v, sh, &scratch);
}

/** hosmc_q_bound(v, -k) for 1 <= k <= 30 with the shift as literals: v 2^k saturated to int32,
 *  never flagged; lim = 2^(31-k), mul = 2^k (the range check precedes the multiplication). */
static inline int32_t hosmc_q_bound_up(int32_t v, int32_t lim, int32_t mul)
{
    if (v >= lim) { return INT32_MAX; }
    if (v < -lim) { return INT32_MIN; }
    return v * mul;
}

/** Clamp a to [lo, hi] (all in one format), flagging the bit when active. */
static inline int32_t hosmc_q_clamp(int32_t a, int32_t lo, int32_t hi, uint32_t bit, uint32_t *flags)
{
    if (a < lo) { *flags |= bit; return lo; }
    if (a > hi) { *flags |= bit; return hi; }
    return a;
}

/** round(num / den), half up, saturated to int32 (HOSMC_Q_FLAG_SAT); defined for every
 *  int64 pair: den == 0 saturates by the sign of num (0 / 0 = 0). The generated step passes
 *  num = a 2^s or den = b 2^-s with |s| <= 30 (codegen.ranges.DIV_SHIFT). One 64-bit
 *  unsigned division (and its remainder). */
static inline int32_t hosmc_q_div(int64_t num, int64_t den, uint32_t *flags)
{
    uint64_t n, d, q, rem;
    int neg, up;
    if (den == 0) {
        if (num == 0) { return 0; }
        *flags |= HOSMC_Q_FLAG_SAT;
        return num > 0 ? INT32_MAX : INT32_MIN;
    }
    neg = (num < 0) != (den < 0);
    n = num < 0 ? 0u - (uint64_t)num : (uint64_t)num;
    d = den < 0 ? 0u - (uint64_t)den : (uint64_t)den;
    q = n / d;
    rem = n - q * d;
    up = neg ? (rem > d - rem) : (rem >= d - rem);
    q += (uint64_t)up;
    if (neg) {
        if (q > 2147483648u) { *flags |= HOSMC_Q_FLAG_SAT; return INT32_MIN; }
        return (int32_t)(-(int64_t)q);
    }
    if (q > 2147483647u) { *flags |= HOSMC_Q_FLAG_SAT; return INT32_MAX; }
    return (int32_t)q;
}

/** a / b clamped to [0, 1], in Q1.30: 0 where a == 0, b == 0 or the signs differ, 2^30 where
 *  |a| 2^sa >= |b| 2^sb; else both magnitudes (aligned by the left shifts sa, sb <= 31) are
 *  shifted right together until the divisor is below 2^32, and the result is
 *  (floor(A 2^31 / B) + 1) / 2 (round half up). Defined for every int32 pair. */
static inline int32_t hosmc_q_ratio(int32_t a, int32_t b, int sa, int sb)
{
    uint64_t A, B;
    int i;
    if (a == 0 || b == 0 || ((a < 0) != (b < 0))) { return 0; }
    A = (uint64_t)(a < 0 ? -(int64_t)a : (int64_t)a) << sa;
    B = (uint64_t)(b < 0 ? -(int64_t)b : (int64_t)b) << sb;
    if (A >= B) { return (int32_t)1 << 30; }
    for (i = 0; i < 31; i++) {
        if ((B >> 32) != 0u) { A >>= 1; B >>= 1; }
    }
    return (int32_t)((((A << 31) / B) + 1u) >> 1);
}

/** Accumulator step: acc + round(g h 2^-sh), clamped to [-lim, lim] (int64, one format). */
static inline int64_t hosmc_q_acc_add(int64_t acc, int32_t g, int32_t h, int sh, int64_t lim, uint32_t bit, uint32_t *flags)
{
    const int64_t v = acc + hosmc_q_shift64((int64_t)g * (int64_t)h, sh);
    if (v > lim) { *flags |= bit; return lim; }
    if (v < -lim) { *flags |= bit; return -lim; }
    return v;
}

#endif /* HOSMC_Q_H */
