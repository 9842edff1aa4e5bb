/* The position servo's loop: see boram_servo.h and docs/servo.md. */
#include "boram_servo.h"

void bs_loop_reset(struct bs_loop* s) {
  uint8_t j;
  for (j = 0; j <= BP_SERVO_MAX_ORDER; ++j) {
    s->e[j] = 0.0f;
    s->u[j] = 0.0f;
  }
}

/* x is finite: not NaN (x == x) and not infinite. */
static uint8_t is_finite(float x) { return (uint8_t)(x == x && x - x == 0.0f); }

uint8_t bs_servo_valid(const struct bp_servo* c) {
  uint8_t j;
  if (c->order > BP_SERVO_MAX_ORDER) return 0;
  for (j = 0; j <= c->order; ++j) {
    if (!is_finite(c->b[j])) return 0;
  }
  for (j = 0; j < c->order; ++j) {
    if (!is_finite(c->a[j])) return 0;
  }
  return 1;
}

int16_t bs_loop_step(struct bs_loop* s, const struct bp_servo* c, int16_t enc_counts) {
  const uint8_t n = c->order > BP_SERVO_MAX_ORDER ? BP_SERVO_MAX_ORDER : c->order;
  uint8_t j;
  float u;
  for (j = n; j > 0; --j) {
    s->e[j] = s->e[j - 1];
    s->u[j] = s->u[j - 1];
  }
  s->e[0] = (float)((int32_t)c->step_counts - (int32_t)enc_counts);
  u = c->b[0] * s->e[0];
  for (j = 1; j <= n; ++j) u += c->b[j] * s->e[j] - c->a[j - 1] * s->u[j];
  s->u[0] = u;
  if (!(u == u)) return 0;
  if (u >= 255.0f) return 255;
  if (u <= -255.0f) return -255;
  return (int16_t)(u < 0.0f ? u - 0.5f : u + 0.5f);
}
