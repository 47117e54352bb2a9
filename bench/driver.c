/*
 * Benchmark driver: replays a recorded closed-loop history through one
 * controller's step function, for callgrind. Build with -DMODEL=name and
 * -DMODEL_HEADER="\"name.h\"". Usage: driver TRACE [print] (lines "y r u_applied");
 * with "print", each computed u_k is printed. With -DFIXED_POINT the model is an
 * integer controller: y, r and u are converted outside the step (not counted).
 */
#include MODEL_HEADER

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define API(suffix) CAT(MODEL, suffix)
#define MAX_STEPS 100000

static double recorded[MAX_STEPS][3];

int main(int argc, char **argv)
{
    API(_state) s;
    FILE *file;
    int steps = 0, k, print;
    double checksum = 0.0;
    if (argc < 2 || argc > 3 || !(file = fopen(argv[1], "r"))) {
        fprintf(stderr, "usage: driver TRACE [print]\n");
        return 2;
    }
    print = argc == 3 && strcmp(argv[2], "print") == 0;
    while (steps < MAX_STEPS && fscanf(file, "%lf %lf %lf", &recorded[steps][0], &recorded[steps][1], &recorded[steps][2]) == 3) {
        ++steps;
    }
    fclose(file);
    API(_init)(&s);
    for (k = 0; k < steps; ++k) {
#ifdef FIXED_POINT
        const API(_int) y = API(_y_from_real)(recorded[k][0]);
        const API(_int) r = API(_r_from_real)(recorded[k][1]);
        const double u = API(_u_to_real)(API(_step)(&s, y, r));
        s.u[0] = API(_u_from_real)(recorded[k][2]); /* the applied input of the recorded loop */
#else
        const double u = (double)API(_step)(&s, recorded[k][0], recorded[k][1]);
        s.u[0] = recorded[k][2]; /* the applied input of the recorded loop */
#endif
        checksum += u;
        if (print) {
            printf("%.17g\n", u);
        }
    }
    if (!print) {
        printf("%d steps, checksum %.17g\n", steps, checksum);
    }
    return 0;
}
