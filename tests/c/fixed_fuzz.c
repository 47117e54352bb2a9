/*
 * Fuzz harness for a generated fixed-point controller, for sanitizer builds.
 * Build with -DMODEL=name -DMODEL_HEADER="\"name.h\"" -DWORD=32|16 and the
 * generated name.c; SIGNAL_ARGS may add ", pick()" per measured signal.
 *   fixed_fuzz STEPS SEED   extreme, random and small inputs through init_at,
 *                           step and track; prints the OR of all status flags
 */
#include MODEL_HEADER

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define API(suffix) CAT(MODEL, suffix)
#ifndef SIGNAL_ARGS
#define SIGNAL_ARGS
#endif
#if WORD == 16
#define VALUE_MIN INT16_MIN
#define VALUE_MAX INT16_MAX
#else
#define VALUE_MIN INT32_MIN
#define VALUE_MAX INT32_MAX
#endif

static uint64_t seed_state;

static uint32_t next(void)
{
    seed_state ^= seed_state << 13;
    seed_state ^= seed_state >> 7;
    seed_state ^= seed_state << 17;
    return (uint32_t)(seed_state >> 32);
}

/* Extremes, anything at all, and values near zero (where the run usually is). */
static API(_int) pick(void)
{
    const uint32_t kind = next() % 8u;
    const int64_t span = (int64_t)VALUE_MAX - (int64_t)VALUE_MIN + 1;
    const int64_t any = (int64_t)VALUE_MIN + (int64_t)(next() % (uint64_t)span);
    switch (kind) {
    case 0:
        return (API(_int))VALUE_MIN;
    case 1:
        return (API(_int))VALUE_MAX;
    case 2:
        return 0;
    case 3:
        return (API(_int))any;
    default:
        return (API(_int))(any / (int64_t)(1 << (next() % 12u + 2u)));
    }
}

int main(int argc, char **argv)
{
    API(_state) s;
    long k, steps;
    unsigned seen = 0u;
    if (argc != 3) {
        fprintf(stderr, "usage: fixed_fuzz STEPS SEED\n");
        return 2;
    }
    steps = strtol(argv[1], NULL, 10);
    seed_state = (uint64_t)strtoull(argv[2], NULL, 10) | 1u;
    API(_init)(&s);
    for (k = 0; k < steps; ++k) {
        const API(_int) y = pick();
        const API(_int) r = pick();
        if (k % 1000 == 999) {
            API(_init_at)(&s, pick(), pick() SIGNAL_ARGS);
        } else if (k % 7 == 3) {
            API(_track)(&s, y, r SIGNAL_ARGS, pick());
        } else {
            (void)API(_step)(&s, y, r SIGNAL_ARGS);
        }
        seen |= API(_status)(&s);
    }
    printf("fuzzed %ld steps, flags %u\n", steps, seen);
    return 0;
}
