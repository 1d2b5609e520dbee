/*
 * batch.c - many input sequences through one generated controller step in one call, for the
 * input property test (tests/test_input_property.py, issue 12 item 1). Built per controller and
 * format with the project's flags and -DPROP_P=<prefix> -DPROP_FMT=<f64|f32|q>
 * -DPROP_HEADER='"<prefix>.h"' into a shared library that Python calls through ctypes.
 *
 * prop_run: n_seq sequences of n_steps input records each (row-major, sequence after
 * sequence); every sequence starts from init() with the default parameters; after each step
 * the outputs and a copy of the state are written to out[j] and st[j] (j = seq * n_steps + k).
 * Returns 0, or init's error code.
 */
#include <stddef.h>

#include PROP_HEADER

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define TY(n) CAT(CAT(CAT(PROP_P, _), n), CAT(CAT(_, PROP_FMT), _t))
#define FN(n) CAT(CAT(CAT(PROP_P, _), n), CAT(_, PROP_FMT))

size_t prop_sizeof(int which);
int prop_run(long n_seq, long n_steps, const TY(input) *in, TY(output) *out, TY(state) *st);

/* The struct sizes, so that the caller can check its view of the layout (0 input, 1 output, 2 state). */
size_t prop_sizeof(int which)
{
    return which == 0 ? sizeof(TY(input)) : (which == 1 ? sizeof(TY(output)) : sizeof(TY(state)));
}

int prop_run(long n_seq, long n_steps, const TY(input) *in, TY(output) *out, TY(state) *st)
{
    long i, k;
    for (i = 0; i < n_seq; i++) {
        TY(state) s;
        int rc = FN(init)(&CAT(CAT(PROP_P, _default_params_), PROP_FMT), &s);
        if (rc != 0) {
            return rc;
        }
        for (k = 0; k < n_steps; k++) {
            size_t j = (size_t)(i * n_steps + k);
            FN(step)(&CAT(CAT(PROP_P, _default_params_), PROP_FMT), &s, &in[j], &out[j]);
            st[j] = s;
        }
    }
    return 0;
}
