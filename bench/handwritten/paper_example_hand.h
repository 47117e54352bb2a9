/*
 * paper_example_hand.h: the paper example's controller written by hand from
 * eqs. (16)-(18), as a careful embedded engineer would: the same shift reuse,
 * fault handling, b_min fallback and status flags as the generated code, and
 * the same API. The benchmark's practical floor (bench/run.py).
 */
#ifndef PAPER_EXAMPLE_HAND_H
#define PAPER_EXAMPLE_HAND_H

#define PAPER_EXAMPLE_HAND_STATUS_GAINS_HELD 4u
#define PAPER_EXAMPLE_HAND_STATUS_INPUT_FAULT 8u
#define PAPER_EXAMPLE_HAND_STATUS_NUMERIC_FAULT 16u

typedef struct paper_example_hand_state {
    double y[3];      /* y[k-1] .. y[k-3] */
    double u[3];      /* u[k-1] .. u[k-3] */
    double a1[3];     /* a1 at chi[k+3] of the last 3 samples: shifts 2, 1, 0 now */
    double a2[3];
    double a3[3];
    double b[3];
    double fbar[3];   /* previous fbar_i */
    double bg[2];     /* previous b(3-i) gbar_i */
    double divisor;   /* previous b_3 */
    double r;         /* last valid command */
    unsigned status;
} paper_example_hand_state;

void paper_example_hand_init(paper_example_hand_state *s);
double paper_example_hand_step(paper_example_hand_state *s, double y, double r);
unsigned paper_example_hand_status(const paper_example_hand_state *s);

#endif
