/*
 * telerun shared-memory protocol, version 3: the payloads of the iceoryx2 services
 *   telerun/device/NAME/pose   (publish-subscribe DevicePose, plus an event of the same name)
 *   telerun/device/NAME/force  (publish-subscribe DeviceForce)
 *   telerun/robot/NAME/command (publish-subscribe RobotCommand, plus an event)
 *   telerun/robot/NAME/state   (publish-subscribe RobotState, plus an event)
 * Native endianness, no padding. Positions in m (device frame: x forward, y lateral, z up),
 * forces in N, angles in rad, stamps CLOCK_MONOTONIC ns. The iceoryx2 type names are the
 * struct names below without the "telerun_" prefix (DevicePose, DeviceForce, RobotCommand,
 * RobotState). See devices/README.md.
 * Version 3 grew the robot messages to twelve joints, four feet with their lateral values
 * and a 3-D base (the quadruped); a planar robot leaves those zero. The device messages are
 * those of version 1.
 */
#ifndef TELERUN_DEVICE_H
#define TELERUN_DEVICE_H

#include <stdint.h>

#define TELERUN_MAX_JOINTS 12
#define TELERUN_MAX_FEET 4

/* Bridge -> telerun, 72 bytes. */
typedef struct telerun_DevicePose {
    uint64_t seq;          /* +1 per pose */
    uint64_t stamp_ns;     /* when the pose was read */
    double position[3];    /* x_do, m */
    double velocity[3];    /* dx_do/dt, m/s */
    uint32_t buttons;      /* device specific */
    uint32_t flags;        /* 0 */
} telerun_DevicePose;

/* telerun -> bridge, 56 bytes. enable == 0: command zero force. */
typedef struct telerun_DeviceForce {
    uint64_t seq;          /* +1 per force */
    uint64_t pose_seq;     /* seq of the newest pose this force answers */
    uint64_t stamp_ns;     /* when the force was computed */
    double force[3];       /* N, finite, within the device's rated force */
    uint32_t enable;       /* 1: apply force; 0: zero force */
    uint32_t reserved;     /* 0 */
} telerun_DeviceForce;

/* telerun -> robot, 112 bytes. joints == 0: a query, answer without stepping. */
typedef struct telerun_RobotCommand {
    uint64_t seq;
    double q_d[TELERUN_MAX_JOINTS];  /* targets, rad */
    uint32_t enabled;                /* 1: motors powered */
    uint32_t joints;                 /* valid targets */
} telerun_RobotCommand;

/* robot -> telerun, 1104 bytes: the state after the step answering command seq. */
typedef struct telerun_RobotState {
    uint64_t seq;
    double t;
    uint32_t joints;
    uint32_t feet;
    double q_a[TELERUN_MAX_JOINTS];
    double qd_a[TELERUN_MAX_JOINTS];
    double q_u[TELERUN_MAX_JOINTS];
    double qd_u[TELERUN_MAX_JOINTS];
    double tau_j[TELERUN_MAX_JOINTS];
    double energy;         /* eq. 3.11 since the robot started, J: integral of tau_j qd_a */
    double base[8];        /* x, z, vx, vz, ax, az, gamma, gamma_rate (world) */
    double foot[TELERUN_MAX_FEET][11]; /* contact, fx, fz, x_B, z_B, x_W, z_W, clearance,
                                          fy, y_B, y_W */
    double com[4];         /* x_W, z_W, x_B, z_B */
    double spatial[17];    /* a 3-D base: y, vy, ay, qw, qx, qy, qz (W from B), wx, wy, wz (W),
                              com_y_W, com_y_B, zmp_x, zmp_y, cop_x, cop_y, margin */
    uint64_t status;       /* 0 ok, 1 diverged */
} telerun_RobotState;

#endif
