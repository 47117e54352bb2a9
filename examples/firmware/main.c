/*
 * A minimal control loop around a generated controller (here the paper's
 * example in float, generated/paper_example_float.h): one controller
 * instance, one call per fixed sample tick.
 *
 * The board_* functions are the integration points: provide them for your
 * hardware (timer interrupt or SysTick for the tick, ADC for y, DAC/PWM for u).
 * See firmware.mk for how to link the generated files.
 */
#include "paper_example_float.h"

/* Board support, provided by the integrator. */
void board_init(void);
void board_wait_for_tick(void);                       /* blocks until the next sample instant */
paper_example_float_real board_read_output(void);     /* y_k, just measured (NaN if the sensor failed) */
paper_example_float_real board_read_command(void);    /* r_k */
void board_write_input(paper_example_float_real u);   /* u_k to the actuator */
void board_report_status(unsigned flags);             /* optional diagnostics */

int main(void)
{
    paper_example_float_state controller; /* all controller memory: no heap, no globals */

    board_init();
    paper_example_float_init(&controller);
    for (;;) {
        board_wait_for_tick();
        {
            const paper_example_float_real y = board_read_output();
            const paper_example_float_real r = board_read_command();
            /* the computation delay is part of the model's delay: apply u_k now */
            board_write_input(paper_example_float_step(&controller, y, r));
        }
        if (paper_example_float_status(&controller) != 0u) {
            board_report_status(paper_example_float_status(&controller));
        }
    }
}
