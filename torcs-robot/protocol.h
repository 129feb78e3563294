/*
 * abfcert TORCS robot: the lock-step UDP protocol.
 *
 * Copyright (C) 2025 the abfcert authors.
 * SPDX-License-Identifier: GPL-2.0-or-later
 *
 * Every datagram is a 16-byte header followed by little-endian IEEE-754 doubles. The
 * robot sends one STATE after each 20 ms control period and waits for one request; the
 * Python side (abfcert/torcs/protocol.py) reads the field lists below from this file, so
 * the order here is the wire order. Do not reorder: append, and bump ABFT_VERSION.
 */
#ifndef ABFCERT_TORCS_PROTOCOL_H
#define ABFCERT_TORCS_PROTOCOL_H

#include <stdint.h>

#define ABFT_MAGIC 0x54464241u /* "ABFT" read as a little-endian uint32 */
#define ABFT_VERSION 2u

/* Message kinds (header.kind). */
#define ABFT_KIND_STATE 1u   /* robot -> python: the state after a control period */
#define ABFT_KIND_ERROR 2u   /* robot -> python: a request was refused; state[0] = code */
#define ABFT_KIND_BYE 3u     /* robot -> python: the race ended, no more states */
#define ABFT_KIND_ACT 10u    /* python -> robot: apply the action for the next period */
#define ABFT_KIND_SAVE 11u   /* python -> robot: snapshot the car into slot `slot` */
#define ABFT_KIND_RESTORE 12u /* python -> robot: restore slot `slot` (bit-exact) */
#define ABFT_KIND_PLACE 13u  /* python -> robot: restore slot 0, then place at `pose` */
#define ABFT_KIND_END 14u    /* python -> robot: end the race and exit */

/* Error codes (state[0] of an ERROR message). */
#define ABFT_ERR_BAD_REQUEST 1
#define ABFT_ERR_NO_RESET 2  /* in-process reset disabled: the struct-layout guard failed */
#define ABFT_ERR_BAD_SLOT 3
#define ABFT_ERR_BAD_POSE 4

#define ABFT_SLOTS 8

typedef struct {
    uint32_t magic;
    uint16_t version;
    uint16_t kind;
    uint32_t seq;   /* echoed by the robot in its answer */
    uint32_t token; /* session token from ABFCERT_TORCS_TOKEN; other senders are ignored */
} abft_header;

/* The state message, one double each. Units: m, rad, s, m/s, rad/s. */
#define ABFT_STATE_FIELDS(X) \
    X(d_e)            /* signed distance from the centre line, + left */ \
    X(theta_e)        /* heading error: car yaw - track tangent, in (-pi, pi] */ \
    X(v_x)            /* speed along the car's x axis */ \
    X(v_y)            /* speed along the car's y axis, + left */ \
    X(r)              /* yaw rate, + counter-clockwise */ \
    X(kappa)          /* centre-line curvature here, + left turn */ \
    X(kappa_5)        /* curvature 5 m ahead along the centre line */ \
    X(kappa_10)       \
    X(kappa_20)       \
    X(kappa_40)       \
    X(width)          /* track width here */ \
    X(to_left)        /* distance to the left edge */ \
    X(to_right)       /* distance to the right edge */ \
    X(v_z)            \
    X(accel_x)        \
    X(accel_y)        \
    X(damage)         \
    X(dist_raced)     \
    X(dist_from_start) \
    X(track_length)   \
    X(sim_time)       /* the engine's clock, s */ \
    X(substeps)       /* 2 ms physics steps since the race started */ \
    X(step)           /* control periods since the robot took over */ \
    X(laps)           \
    X(car_state)      /* the engine's RM_CAR_STATE_* bits */ \
    X(race_state)     /* the engine's RM_RACE_* bits */ \
    X(engine_rpm)     /* engine speed, rad/s */ \
    X(gear)           \
    X(steer_cmd)      /* commands applied during the period that just ended */ \
    X(accel_cmd)      \
    X(brake_cmd)      \
    X(pos_x)          \
    X(pos_y)          \
    X(pos_z)          \
    X(yaw)            \
    X(roll)           \
    X(pitch)          \
    X(seg_id)         \
    X(spin_fr)        /* wheel spin velocities, rad/s */ \
    X(spin_fl)        \
    X(spin_rr)        \
    X(spin_rl)        \
    X(steer_lock)     /* steer command 1 means this angle, rad */ \
    X(fuel)           \
    X(cur_lap_time)   \
    X(last_lap_time)  \
    X(collision)      /* the simulator's collision bits of the last physics step */ \
    X(resets)         /* in-process resets so far */ \
    X(reset_ok)       /* 1 when the struct-layout guard passed */ \
    X(speed)          /* |velocity| */ \
    X(d_e_fine)       /* d_e .. r after the first 2 ms physics step of the period that */ \
    X(theta_e_fine)   /* just ended (NaN after a reset with no period since): a 2 ms */ \
    X(v_x_fine)       /* transition of the loop under the period's command */ \
    X(v_y_fine)       \
    X(r_fine)

/* The request message. */
#define ABFT_REQUEST_FIELDS(X) \
    X(steer)          /* [-1, 1] times steer_lock */ \
    X(accel)          /* throttle [0, 1] */ \
    X(brake)          /* [0, 1] */ \
    X(clutch)         /* [0, 1], 1 = disengaged */ \
    X(gear)           /* -1 .. 6, used when auto_gear is 0 */ \
    X(auto_gear)      /* 1: the robot shifts by engine speed */ \
    X(slot)           /* SAVE / RESTORE slot */ \
    X(pose_dist)      /* PLACE: distance from the start line along the centre line */ \
    X(pose_d_e)       \
    X(pose_theta_e)   \
    X(pose_v_x)       \
    X(pose_v_y)       \
    X(pose_r)

#define ABFT_COUNT(name) +1
enum { ABFT_STATE_N = 0 ABFT_STATE_FIELDS(ABFT_COUNT) };
enum { ABFT_REQUEST_N = 0 ABFT_REQUEST_FIELDS(ABFT_COUNT) };

#define ABFT_INDEX(name) ABFT_S_##name,
enum { ABFT_STATE_FIELDS(ABFT_INDEX) ABFT_S_END_ };
#undef ABFT_INDEX
#define ABFT_INDEX(name) ABFT_R_##name,
enum { ABFT_REQUEST_FIELDS(ABFT_INDEX) ABFT_R_END_ };
#undef ABFT_INDEX

#endif
