/* Minimal Cortex-M start-up for the emulated MPS2 boards: a vector table with
 * the initial stack and the reset handler, which enables the FPU (when there
 * is one) and enters newlib's semihosting start-up (rdimon), which calls main. */
extern void _start(void);
extern unsigned long __stack;
void reset_handler(void);

void reset_handler(void)
{
#if defined(__ARM_FP)
    /* CP10/CP11 full access before any floating-point instruction runs */
    *(volatile unsigned long *)0xE000ED88UL |= 0xFUL << 20;
    __asm__ volatile("dsb\n\tisb");
#endif
    _start();
}

__attribute__((section(".vectors"), used)) void (*const vector_table[2])(void) = {
    (void (*)(void))&__stack,
    reset_handler,
};
