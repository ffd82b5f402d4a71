/* The sensor samples of the C test's flight (test_capi.c) and of its C++
 * reference (capi_reference.cpp), written once in C99: the prediction model's
 * state after an IMU interval read as the vehicle's sensors would read it.
 * Both programs compile it with floating-point contraction off, so the
 * samples, hence the commands, are the same bit for bit.
 *
 * Per 5 ms IMU interval ending at tick j: the IMU (gyro = body rates, specific
 * force = the interval's mean acceleration less gravity, in body axes), the
 * gimbal encoders and the leg switches (closed below 2 cm); every 4th tick
 * the attitude and the altimeter (height, valid from 5 cm); every 20th the
 * position and velocity. */
#ifndef VTVL_TEST_FLIGHT_LOOP_H
#define VTVL_TEST_FLIGHT_LOOP_H

#include "vtvl/vtvl.h"

#define FLIGHT_IMU_DT 0.005         /* [s] */
#define FLIGHT_TICKS_PER_STEP 20    /* IMU intervals per control step (10 Hz) */
#define FLIGHT_STEPS 100            /* ten seconds */
#define FLIGHT_DELAY 0.01           /* compute delay: the command applies 10 ms after the instant [s] */
#define FLIGHT_GRAVITY 9.80665      /* the prediction model's [m/s^2] */

static void flight_to_body(const double q[4], const double n[3], double b[3]) {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  b[0] = (1 - 2 * (y * y + z * z)) * n[0] + 2 * (x * y + w * z) * n[1] + 2 * (x * z - w * y) * n[2];
  b[1] = 2 * (x * y - w * z) * n[0] + (1 - 2 * (x * x + z * z)) * n[1] + 2 * (y * z + w * x) * n[2];
  b[2] = 2 * (x * z + w * y) * n[0] + 2 * (y * z - w * x) * n[1] + (1 - 2 * (x * x + y * y)) * n[2];
}

/* The samples at the end of tick j (x before, xn after the interval); returns their number (<= 6). */
static int flight_samples(int j, const double x[VTVL_NX], const double xn[VTVL_NX], vtvl_sensor_sample* s) {
  const double t = j * FLIGHT_IMU_DT;
  const double height = -xn[9];
  double f_ned[3], f_body[3];
  int n = 0, i;
  for (i = 0; i < 3; ++i) f_ned[i] = (xn[10 + i] - x[10 + i]) / FLIGHT_IMU_DT;
  f_ned[2] -= FLIGHT_GRAVITY;
  flight_to_body(xn, f_ned, f_body);
  for (i = 0; i < 6; ++i) {
    int k;
    s[i].t_s = t;
    for (k = 0; k < 7; ++k) s[i].v[k] = 0;
  }
  s[n].kind = VTVL_SENSOR_IMU;
  for (i = 0; i < 3; ++i) {
    s[n].v[i] = xn[4 + i];
    s[n].v[3 + i] = f_body[i];
  }
  ++n;
  s[n].kind = VTVL_SENSOR_ENCODER;
  for (i = 0; i < 3; ++i) s[n].v[i] = xn[13 + i];
  ++n;
  s[n].kind = VTVL_SENSOR_LEG_CONTACT;
  s[n].v[0] = height < 0.02 ? 1 : 0;
  s[n].v[1] = height < 0.02 ? 15 : 0;
  ++n;
  if (j % 4 == 0) {
    s[n].kind = VTVL_SENSOR_ATTITUDE;
    for (i = 0; i < 4; ++i) s[n].v[i] = xn[i];
    ++n;
    s[n].kind = VTVL_SENSOR_ALTIMETER;
    s[n].v[0] = height;
    s[n].v[1] = height >= 0.05 ? 1 : -1;
    ++n;
  }
  if (j % 20 == 0) {
    s[n].kind = VTVL_SENSOR_POSITION;
    for (i = 0; i < 3; ++i) {
      s[n].v[i] = xn[7 + i];
      s[n].v[3 + i] = xn[10 + i];
    }
    ++n;
  }
  return n;
}

#endif
