/* See paper_example_hand.h. */
#include "paper_example_hand.h"

#include <math.h>

/* D(z^-1) for the poles 0.2, 0.2, 0.5 +- 0.4j, 0.7, 0.7 */
#define D1 (-2.8)
#define D2 3.3
#define D4 0.7185
#define D5 (-0.12292)
#define D6 0.008036000000000001
#define DC_GAIN 0.02361599999999997 /* D(1) = b_3 k_I */
#define B_MIN 1e-6

typedef struct {
    double a1, a2, a3, b; /* at chi[k+3] */
    double fbar[3], bg[2], divisor;
} sample;

/* eqs. (16)-(17) with the SDPs at shift 3 fresh and shifts 2, 1 from the history */
static void gains(const paper_example_hand_state *s, double y, sample *w)
{
    double g1, g2;
    w->a1 = 0.2 * y - 0.7;
    w->a2 = 0.3 * s->y[0] * s->u[1];
    w->a3 = -1.2 * s->y[1] - 0.8;
    w->b = 0.1 * atan(s->u[0]) + 2.5;
    g1 = -w->a1 + 1.0 + D1;
    g2 = -w->a2 - s->a1[0] * g1 + 1.0 + D1 + D2;
    w->fbar[2] = -s->a3[1] * g2 - D6;
    w->fbar[1] = -s->a2[1] * g2 - s->a3[0] * g1 - D5 - D6;
    w->fbar[0] = -s->a1[1] * g2 - s->a2[0] * g1 - w->a3 - D4 - D5 - D6;
    w->bg[0] = s->b[0] * g1;
    w->bg[1] = s->b[1] * g2;
    w->divisor = w->b;
}

void paper_example_hand_init(paper_example_hand_state *s)
{
    sample w;
    int i;
    for (i = 0; i < 3; ++i) {
        s->y[i] = 0.0;
        s->u[i] = 0.0;
        s->a1[i] = -0.7;
        s->a2[i] = 0.0;
        s->a3[i] = -0.8;
        s->b[i] = 2.5;
    }
    gains(s, 0.0, &w);
    for (i = 0; i < 3; ++i) {
        s->fbar[i] = w.fbar[i];
    }
    s->bg[0] = w.bg[0];
    s->bg[1] = w.bg[1];
    s->divisor = w.divisor;
    s->r = 0.0;
    s->status = 0u;
}

static void push(double *history, double value, unsigned *status)
{
    history[2] = history[1];
    history[1] = history[0];
    if (isfinite(value)) {
        history[0] = value;
    } else {
        *status |= PAPER_EXAMPLE_HAND_STATUS_NUMERIC_FAULT;
    }
}

double paper_example_hand_step(paper_example_hand_state *s, double y, double r)
{
    sample w;
    unsigned status = 0u;
    double u;
    if (!isfinite(y)) {
        const double predicted = -s->a1[2] * s->y[0] - s->a2[2] * s->y[1] - s->a3[2] * s->y[2] + s->b[2] * s->u[2];
        y = isfinite(predicted) ? predicted : s->y[0];
        status |= PAPER_EXAMPLE_HAND_STATUS_INPUT_FAULT;
    }
    if (!isfinite(r)) {
        r = s->r;
        status |= PAPER_EXAMPLE_HAND_STATUS_INPUT_FAULT;
    }
    gains(s, y, &w);
    if (!(fabs(w.divisor) >= B_MIN)) {
        w.fbar[0] = s->fbar[0];
        w.fbar[1] = s->fbar[1];
        w.fbar[2] = s->fbar[2];
        w.bg[0] = s->bg[0];
        w.bg[1] = s->bg[1];
        w.divisor = s->divisor;
        status |= PAPER_EXAMPLE_HAND_STATUS_GAINS_HELD;
    }
    /* eq. (18) */
    u = (s->divisor * s->u[0]
         - (w.fbar[0] * y - s->fbar[0] * s->y[0])
         - (w.fbar[1] * s->y[0] - s->fbar[1] * s->y[1])
         - (w.fbar[2] * s->y[1] - s->fbar[2] * s->y[2])
         - (w.bg[0] * s->u[0] - s->bg[0] * s->u[1])
         - (w.bg[1] * s->u[1] - s->bg[1] * s->u[2])
         + DC_GAIN * (r - y)) / w.divisor;
    if (!isfinite(u)) {
        u = s->u[0];
        status |= PAPER_EXAMPLE_HAND_STATUS_NUMERIC_FAULT;
    }
    push(s->a1, w.a1, &status);
    push(s->a2, w.a2, &status);
    push(s->a3, w.a3, &status);
    push(s->b, w.b, &status);
    if (isfinite(w.fbar[0]) && isfinite(w.fbar[1]) && isfinite(w.fbar[2]) && isfinite(w.bg[0]) && isfinite(w.bg[1]) && isfinite(w.divisor)) {
        s->fbar[0] = w.fbar[0];
        s->fbar[1] = w.fbar[1];
        s->fbar[2] = w.fbar[2];
        s->bg[0] = w.bg[0];
        s->bg[1] = w.bg[1];
        s->divisor = w.divisor;
    } else {
        status |= PAPER_EXAMPLE_HAND_STATUS_NUMERIC_FAULT;
    }
    s->y[2] = s->y[1];
    s->y[1] = s->y[0];
    s->y[0] = y;
    s->u[2] = s->u[1];
    s->u[1] = s->u[0];
    s->u[0] = u;
    s->r = r;
    s->status = status;
    return u;
}

unsigned paper_example_hand_status(const paper_example_hand_state *s)
{
    return s->status;
}
