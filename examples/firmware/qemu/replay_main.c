/* Replays a recorded closed-loop history on the target and prints each u_k
 * through semihosting, so a host test can compare target and host results.
 * recording.h (made by the test) defines MODEL, MODEL_HEADER, RECORDED_STEPS and
 * recorded_y[], recorded_r[], recorded_u[] (the applied inputs). With -DFIXED_POINT
 * the model is an integer controller and the recorded reals are converted here. */
#include "recording.h"
#include MODEL_HEADER

#include <stdio.h>

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define API(suffix) CAT(MODEL, suffix)

int main(void)
{
    API(_state) s;
    int k;
    API(_init)(&s);
    for (k = 0; k < RECORDED_STEPS; ++k) {
#ifdef FIXED_POINT
        const double u = API(_u_to_real)(API(_step)(&s, API(_y_from_real)(recorded_y[k]), API(_r_from_real)(recorded_r[k])));
        printf("%d %.17g %u\n", k, u, API(_status)(&s));
        s.u[0] = API(_u_from_real)(recorded_u[k]); /* the input actually applied: the host's */
#else
        const API(_real) u = API(_step)(&s, recorded_y[k], recorded_r[k]);
        printf("%d %.17g %u\n", k, (double)u, API(_status)(&s));
        /* manual-mode record of the input actually applied: the host's */
        s.u[0] = recorded_u[k];
#endif
    }
    printf("done\n");
    return 0;
}
