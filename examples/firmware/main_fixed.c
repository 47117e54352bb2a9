/*
 * The control loop of main.c with the integer controller (the paper's example
 * with real = "fixed", generated/paper_example_q.h), for a core without an
 * FPU: no floating point anywhere in the loop.
 *
 * Sensor and actuator scaling are done in integers with the header's
 * PAPER_EXAMPLE_Q_*_FRAC_BITS. Here, as an example, a 12-bit ADC spans
 * y = -1 .. +3 (y = -1 + counts / 1024) and a 16-bit DAC spans u = -8 .. +8
 * (code = 32768 + u * 4096); the command arrives in y's units as
 * 1/1024 steps. Adapt the three conversions to your hardware.
 */
#include "paper_example_q.h"

#include <stdint.h>

#if PAPER_EXAMPLE_Q_Y_FRAC_BITS < 10 || PAPER_EXAMPLE_Q_R_FRAC_BITS < 10 || PAPER_EXAMPLE_Q_U_FRAC_BITS < 12
#error "the scaling below assumes at least 10 (y, r) and 12 (u) fraction bits"
#endif

/* Board support, provided by the integrator. */
void board_init(void);
void board_wait_for_tick(void);          /* blocks until the next sample instant */
uint16_t board_read_adc(void);           /* y_k as 12-bit counts */
int32_t board_read_command(void);        /* r_k in 1/1024 units of y */
void board_write_dac(uint16_t code);     /* u_k to the actuator */
void board_report_status(unsigned flags); /* optional diagnostics */

/* y = -1 + counts / 1024, in y's Q format: exact, no rounding. */
static paper_example_q_int output_from_adc(uint16_t counts)
{
    const int shift = PAPER_EXAMPLE_Q_Y_FRAC_BITS - 10;
    return (paper_example_q_int)(((int64_t)counts - 1024) * ((int64_t)1 << shift));
}

/* r in 1/1024 steps, in r's Q format (saturated to the format's range). */
static paper_example_q_int command_from_steps(int32_t steps)
{
    const int64_t limit = INT32_MAX;
    int64_t r = (int64_t)steps * ((int64_t)1 << (PAPER_EXAMPLE_Q_R_FRAC_BITS - 10));
    if (r > limit) {
        r = limit;
    } else if (r < -limit) {
        r = -limit;
    }
    return (paper_example_q_int)r;
}

/* code = 32768 + u * 4096 (rounded down), clamped to the DAC's range. The floor
 * shift avoids the implementation-defined >> of a negative number. */
static uint16_t dac_from_input(paper_example_q_int u)
{
    const int shift = PAPER_EXAMPLE_Q_U_FRAC_BITS - 12;
    const int64_t scaled = u >= 0 ? (int64_t)u >> shift : ~(~(int64_t)u >> shift);
    const int64_t code = 32768 + scaled;
    return (uint16_t)(code < 0 ? 0 : (code > 65535 ? 65535 : code));
}

int main(void)
{
    paper_example_q_state controller; /* all controller memory: no heap, no globals */

    board_init();
    paper_example_q_init(&controller);
    for (;;) {
        board_wait_for_tick();
        {
            const paper_example_q_int y = output_from_adc(board_read_adc());
            const paper_example_q_int r = command_from_steps(board_read_command());
            board_write_dac(dac_from_input(paper_example_q_step(&controller, y, r)));
        }
        if (paper_example_q_status(&controller) != 0u) {
            board_report_status(paper_example_q_status(&controller)); /* SATURATED: a range was exceeded */
        }
    }
}
