/* The position servo's controller as the logging firmware runs it
 * (experiment BP_EXP_SERVO, docs/servo.md): the difference equation of a
 * struct bp_servo on one motor, in encoder counts and duty steps. Plain C99,
 * compiled by the firmware (avr-gcc, where float is binary32) and by the host
 * (boram synth runs the very same loop), so the loop exists once. No I/O. */
#ifndef BORAM_SERVO_H
#define BORAM_SERVO_H

#include <stdint.h>

#include "boram_protocol.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The past errors (counts) and outputs (duty steps) of one motor's loop. */
struct bs_loop {
  float e[BP_SERVO_MAX_ORDER + 1];
  float u[BP_SERVO_MAX_ORDER + 1];
};

/* Clears the history: the loop starts from rest. */
void bs_loop_reset(struct bs_loop* s);

/* One sample: e_k = step_counts - enc_counts, then
 *   u_k = sum_j b[j] e_{k-j} - sum_{j>=1} a[j-1] u_{k-j}
 * (the history keeps u_k as computed, before the clip: no anti-windup, as the
 * host's simulation in core/servo.cpp), returned rounded to the nearest duty
 * step and clipped to -255..255 (a value that is not a number gives 0). */
int16_t bs_loop_step(struct bs_loop* s, const struct bp_servo* c, int16_t enc_counts);

/* The checks the firmware makes of a BP_SERVO: 1 when its order is at most
 * BP_SERVO_MAX_ORDER and every coefficient in use is finite. */
uint8_t bs_servo_valid(const struct bp_servo* c);

#ifdef __cplusplus
}
#endif

#endif /* BORAM_SERVO_H */
