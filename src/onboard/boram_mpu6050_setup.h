/* The MPU-6050's set-up the firmwares built with -DBORAM_IMU_MPU6050 run
 * (boram_mpu6050.h writes it to the sensor), in a header of macros alone, so
 * that the host's model of the firmware's step (core/mpu6050) reads the very
 * scales the build sets. Registers from the MPU-6000/6050 register map
 * (RM-MPU-6000A); each may be overridden with -D. */
#ifndef BORAM_MPU6050_SETUP_H
#define BORAM_MPU6050_SETUP_H

/* The set-up this build runs (the host learns it from HELLO):
 * +-2 g (16384 LSB/g): a balancing robot's specific force stays near 1 g;
 * +-500 deg/s (65.5 LSB/(deg/s)): a fall reaches ~5 rad/s, beyond +-250;
 * DLPF_CFG 1 (184 Hz accel, 188 Hz gyro, ~2 ms delay): a loop at 100-200 Hz
 * keeps its phase margin; the gyro then runs at 1 kHz, and SMPLRT_DIV 0
 * makes the registers update at 1 kHz, the accelerometer's own rate. */
#ifndef BM_ACCEL_AFS_SEL
#define BM_ACCEL_AFS_SEL 0
#endif
#ifndef BM_GYRO_FS_SEL
#define BM_GYRO_FS_SEL 1
#endif
#ifndef BM_DLPF_CFG
#define BM_DLPF_CFG 1
#endif
#ifndef BM_SMPLRT_DIV
#define BM_SMPLRT_DIV 0
#endif
/* Sample rate = gyro output rate / (1 + SMPLRT_DIV); the gyro runs at 8 kHz
 * with DLPF_CFG 0 or 7, 1 kHz otherwise. */
#define BM_RATE_HZ ((BM_DLPF_CFG == 0 || BM_DLPF_CFG == 7 ? 8000u : 1000u) / (1u + BM_SMPLRT_DIV))
#if BM_SMPLRT_DIV < 0 || BM_SMPLRT_DIV > 255 || BM_DLPF_CFG < 0 || BM_DLPF_CFG > 7 || \
    BM_ACCEL_AFS_SEL < 0 || BM_ACCEL_AFS_SEL > 3 || BM_GYRO_FS_SEL < 0 || BM_GYRO_FS_SEL > 3
#error "BM_SMPLRT_DIV is 0..255, BM_DLPF_CFG 0..7, BM_ACCEL_AFS_SEL and BM_GYRO_FS_SEL 0..3"
#endif

#endif /* BORAM_MPU6050_SETUP_H */
