/*
 * Stand-alone harness for a generated controller (no cffi, no Python), for
 * sanitizer builds, math-call counting and replays.
 *
 * Build with -DMODEL=name -DMODEL_HEADER="\"name.h\"" and the generated name.c.
 *   harness replay FILE        lines "y r u_applied": prints each computed u_k
 *   harness fuzz STEPS SEED    random, huge, NaN and Inf inputs; checks u is
 *                              finite (and inside [U_MIN, U_MAX] if defined)
 *   harness count STEPS        with -DCOUNT_CALLS and -Wl,--wrap=...: prints
 *                              math-library calls per step
 */
#include MODEL_HEADER

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define API(suffix) CAT(MODEL, suffix)
typedef API(_real) real;
typedef API(_state) state;

#ifdef COUNT_CALLS
static unsigned long calls;
#define WRAP1(name)                                           \
    double __real_##name(double);                             \
    double __wrap_##name(double);                             \
    double __wrap_##name(double x) { ++calls; return __real_##name(x); } \
    float __real_##name##f(float);                            \
    float __wrap_##name##f(float);                            \
    float __wrap_##name##f(float x) { ++calls; return __real_##name##f(x); }
#define WRAP2(name)                                           \
    double __real_##name(double, double);                     \
    double __wrap_##name(double, double);                     \
    double __wrap_##name(double x, double y) { ++calls; return __real_##name(x, y); } \
    float __real_##name##f(float, float);                     \
    float __wrap_##name##f(float, float);                     \
    float __wrap_##name##f(float x, float y) { ++calls; return __real_##name##f(x, y); }
WRAP1(sin) WRAP1(cos) WRAP1(tan) WRAP1(asin) WRAP1(acos) WRAP1(atan) WRAP1(sinh) WRAP1(cosh)
WRAP1(tanh) WRAP1(exp) WRAP1(log) WRAP1(sqrt) WRAP1(cbrt) WRAP2(atan2) WRAP2(pow)
#endif

static unsigned long long rng_state = 88172645463325252ULL;

static unsigned long long next_random(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return rng_state;
}

static double uniform(double low, double high)
{
    return low + (high - low) * ((double)(next_random() >> 11) / 9007199254740992.0);
}

/* A mix of ordinary, huge, tiny and non-finite values of the real type. */
static real nasty(void)
{
    switch (next_random() % 10) {
    case 0: return (real)NAN;
    case 1: return (real)INFINITY;
    case 2: return -(real)INFINITY;
    case 3: return (sizeof(real) == sizeof(float)) ? (real)FLT_MAX : (real)1e300;
    case 4: return (sizeof(real) == sizeof(float)) ? -(real)1e30f : (real)-1e300;
    case 5: return (real)uniform(-1e6, 1e6);
    default: return (real)uniform(-3.0, 3.0);
    }
}

static int replay(const char *path)
{
    state s;
    double y, r, u_applied;
    FILE *file = fopen(path, "r");
    if (!file) {
        perror(path);
        return 2;
    }
    API(_init)(&s);
    while (fscanf(file, "%lf %lf %lf", &y, &r, &u_applied) == 3) {
        const real u = API(_step)(&s, (real)y, (real)r);
        printf("%.17g %u\n", (double)u, API(_status)(&s));
        s.u[0] = (real)u_applied; /* the recorded input, as NAME_track would store it */
    }
    fclose(file);
    return 0;
}

static int fuzz(long steps, unsigned long long seed)
{
    state s;
    long k;
    rng_state ^= seed * 2654435761ULL + 1ULL;
    API(_init)(&s);
    for (k = 0; k < steps; ++k) {
        const unsigned long long dice = next_random() % 100;
        real u;
        const real y = dice < 20 ? nasty() : (real)uniform(-2.0, 2.0);
        const real r = dice % 7 == 0 ? nasty() : (real)uniform(-1.0, 1.0);
        if (dice == 99) {
            API(_init_at)(&s, nasty(), nasty());
            continue;
        }
        if (dice == 98) {
            API(_track)(&s, y, r, nasty());
            continue;
        }
        u = API(_step)(&s, y, r);
        if (!isfinite(u)) {
            fprintf(stderr, "step %ld: non-finite u\n", k);
            return 1;
        }
#ifdef U_MIN
        if (u < (real)U_MIN || u > (real)U_MAX) {
            fprintf(stderr, "step %ld: u = %g outside the limits\n", k, (double)u);
            return 1;
        }
#endif
    }
    printf("fuzzed %ld steps\n", steps);
    return 0;
}

#ifdef COUNT_CALLS
static int count(long steps)
{
    state s;
    long k;
    unsigned long before;
    API(_init)(&s);
    before = calls;
    for (k = 0; k < steps; ++k) {
        /* inputs without math-library calls of our own */
        (void)API(_step)(&s, (real)((double)((k * 37) % 11) / 11.0), (real)1.0);
    }
    printf("%.6f\n", (double)(calls - before) / (double)steps);
    return 0;
}
#endif

int main(int argc, char **argv)
{
    if (argc == 3 && strcmp(argv[1], "replay") == 0) {
        return replay(argv[2]);
    }
    if (argc == 4 && strcmp(argv[1], "fuzz") == 0) {
        return fuzz(atol(argv[2]), strtoull(argv[3], NULL, 10));
    }
#ifdef COUNT_CALLS
    if (argc == 3 && strcmp(argv[1], "count") == 0) {
        return count(atol(argv[2]));
    }
#endif
    fprintf(stderr, "usage: %s replay FILE | fuzz STEPS SEED | count STEPS\n", argv[0]);
    return 2;
}
