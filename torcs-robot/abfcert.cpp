/*
 * abfcert TORCS robot: hands the car to a Python process in lock step over UDP.
 *
 * Copyright (C) 2025 the abfcert authors.
 * SPDX-License-Identifier: GPL-2.0-or-later
 *
 * This program is free software; you can redistribute it and/or modify it under the terms
 * of the GNU General Public License as published by the Free Software Foundation; either
 * version 2 of the License, or (at your option) any later version. See LICENSE.
 *
 * Each call of drive() (every 20 ms of simulated time) sends the state to 127.0.0.1:PORT
 * and blocks until a request arrives: ACT applies an action and returns to the engine;
 * SAVE, RESTORE and PLACE act on the car in place and answer with the new state. The
 * environment variables are read once, in newRace():
 *   ABFCERT_TORCS_PORT        UDP port of the Python side (required)
 *   ABFCERT_TORCS_TOKEN       session token (uint32), other datagrams are ignored
 *   ABFCERT_TORCS_TIMEOUT_MS  give up and exit when no request comes for this long
 *   ABFCERT_TORCS_SETTLE_MS   settle time under brakes after the start (default 1000)
 */
#include <dlfcn.h>
#include <errno.h>
#include <math.h>
#include <netinet/in.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <arpa/inet.h>
#include <unistd.h>
#include <malloc.h>

#include <tgf.h>
#include <track.h>
#include <car.h>
#include <raceman.h>
#include <robot.h>
#include <robottools.h>

#include "sim.h" /* simuv2's tCar, for in-process reset (guarded at start-up) */

#include "protocol.h"

#define ROBOT_NAME "abfcert"

/* ------------------------------------------------------------------ configuration -- */

static int cfg_port = 0;
static uint32_t cfg_token = 0;
static int cfg_timeout_ms = 60000;
static int cfg_settle_ms = 1000;

static long env_long(const char *name, long fallback)
{
    const char *v = getenv(name);
    if (v == NULL || *v == 0) return fallback;
    char *end = NULL;
    long x = strtol(v, &end, 10);
    return (end != NULL && *end == 0) ? x : fallback;
}

static void die(const char *why, int code)
{
    /* A missing Python side must never leave TORCS running: exit the whole process. */
    fprintf(stderr, "abfcert robot: %s\n", why);
    fflush(stderr);
    _exit(code);
}

/* ------------------------------------------------------------------ engine hooks -- */

/* The race engine adds 2 ms steps to a double and calls the robots when the sum has
 * grown by >= 20 ms since the last call; rounding makes that 11 steps now and then. We
 * wrap the simulator's update (exported ReInfo) and, after exactly 10 physics steps, move
 * the engine's "last robot call" time back so that the next step calls us: an exact 20 ms
 * control period. */
static tRmInfo *re = NULL;
static tfSimUpdate sim_update_orig = NULL;
static int substeps_since_drive = 0;
static long long substeps_total = 0;
static int race_running_seen = 0;

/* The path state after the first physics step of a control period: with the state the
 * period started from, a 2 ms transition of the loop under the period's command. */
static double fine_state[5];
static int fine_ok = 0;
static void path_state(double *x, tCarElt *car);

static void sim_update_wrapped(tSituation *s, double dt, int telemetry)
{
    sim_update_orig(s, dt, telemetry);
    if (!(s->_raceState & RM_RACE_RUNNING)) return;
    substeps_total++;
    substeps_since_drive++;
    if (substeps_since_drive == 1 && s->_ncars > 0) {
        path_state(fine_state, s->cars[0]);
        fine_ok = 1;
    }
    if (race_running_seen && substeps_since_drive >= 10) {
        double next = s->currentTime + dt; /* what the engine computes next */
        re->_reLastTime = next - RCM_MAX_DT_ROBOTS - 1e-9;
    }
}

/* ------------------------------------------------------------------ reset guard ---- */

/* In-process reset copies simuv2's private car struct, whose layout we only know from the
 * headers of the source package. Before enabling it, check that fields at many offsets of
 * the live struct hold exactly what the engine copied into the public car. */
static tCar *sim_cars = NULL;
static int reset_ok = 0;
typedef void (*gearbox_fn)(tCar *);
static gearbox_fn sim_gearbox_update = NULL;

static void *sim_symbol(const char *name)
{
    void *sym = dlsym(RTLD_DEFAULT, name);
    if (sym == NULL) {
        char path[1024];
        snprintf(path, sizeof(path), "%smodules/simu/simuv2.so", GetLibDir());
        void *h = dlopen(path, RTLD_NOW | RTLD_NOLOAD);
        if (h != NULL) sym = dlsym(h, name);
    }
    return sym;
}

static tCar *find_sim_cars(void)
{
    void *sym = sim_symbol("SimCarTable");
    return sym == NULL ? NULL : *(tCar **)sym;
}

static int layout_guard(tCarElt *car)
{
    tCar *c = sim_cars;
    if (c == NULL) return 0;
    c = &c[car->index];
    size_t usable = malloc_usable_size(sim_cars);
    int ok = 1;
    ok &= usable >= sizeof(tCar) && usable < sizeof(tCar) + 64;
    ok &= c->ctrl == &car->ctrl;
    ok &= c->carElt == car;
    ok &= c->params == car->_carHandle;
    ok &= c->trkPos.seg == car->_trkPos.seg;
    ok &= c->DynGCg.pos.x == car->pub.DynGCg.pos.x && c->DynGCg.pos.x != 0;
    ok &= c->DynGCg.pos.y == car->pub.DynGCg.pos.y;
    ok &= c->DynGC.pos.az == car->_yaw;
    ok &= c->fuel == car->_fuel && c->fuel > 0;
    ok &= c->dammage == car->_dammage;
    ok &= c->transmission.gearbox.gear == car->_gear;
    ok &= c->engine.rads == car->_enginerpm && c->engine.rads > 0;
    ok &= c->engine.revsLimiter > 0 && c->engine.revsLimiter == car->_enginerpmRedLine;
    ok &= c->speed == car->pub.speed;
    for (int i = 0; i < 4; i++) ok &= c->wheel[i].spinVel == car->_wheelSpinVel(i);
    if (!ok) {
        fprintf(stderr, "abfcert robot: simulator struct layout differs from the headers "
                        "(sizeof(tCar) = %zu, block %zu); in-process reset disabled\n",
                sizeof(tCar), usable);
    }
    return ok;
}

/* ------------------------------------------------------------------ snapshots ------ */

typedef struct {
    int used;
    tCar sim;
    tPublicCar pub;
    tPrivCar priv;
    tCarCtrl ctrl;
    tCarRaceInfo race;
    tReCarInfo info;
    tRmCarRules rules;
    double current_time;
    double delta_time;
    double last_time;
    long long substeps;
    long step;
    double last_cmd[3];
} snapshot;

static snapshot slots[ABFT_SLOTS];
static long resets = 0;

/* ------------------------------------------------------------------ robot state ---- */

static tTrack *track = NULL;
static int sock = -1;
static pid_t parent = 0;
static long step = 0;
static double settle_until = 0;
static int handshaken = 0;
static double last_cmd[3] = {0, 0, 0}; /* steer, accel, brake applied */
static int auto_gear = 1;

static void save_slot(snapshot *p, tCarElt *car, tSituation *s)
{
    p->used = 1;
    p->sim = sim_cars[car->index];
    p->pub = car->pub;
    p->priv = car->priv;
    p->ctrl = car->ctrl;
    p->race = car->race;
    p->info = re->_reCarInfo[car->index];
    p->rules = re->rules[car->index];
    p->current_time = s->currentTime;
    p->delta_time = s->deltaTime;
    p->last_time = re->_reLastTime;
    p->substeps = substeps_total;
    p->step = step;
    memcpy(p->last_cmd, last_cmd, sizeof(last_cmd));
}

static void restore_slot(const snapshot *p, tCarElt *car, tSituation *s)
{
    sim_cars[car->index] = p->sim;
    car->pub = p->pub;
    car->priv = p->priv;
    car->ctrl = p->ctrl;
    tCarPenaltyHead penalties = car->race.penaltyList; /* a list head: keep the live one */
    car->race = p->race;
    car->race.penaltyList = penalties;
    re->_reCarInfo[car->index] = p->info;
    re->rules[car->index] = p->rules;
    s->currentTime = p->current_time;
    s->deltaTime = p->delta_time;
    re->_reLastTime = p->last_time;
    substeps_total = p->substeps;
    step = p->step;
    memcpy(last_cmd, p->last_cmd, sizeof(last_cmd));
    substeps_since_drive = 0;
    fine_ok = 0;
    resets++;
}

/* ------------------------------------------------------------------ track geometry - */

static double seg_curvature(const tTrackSeg *seg)
{
    if (seg->type == TR_LFT) return 1.0 / seg->radius;
    if (seg->type == TR_RGT) return -1.0 / seg->radius;
    return 0.0;
}

static double seg_length(const tTrackSeg *seg)
{
    return seg->type == TR_STR ? seg->length : seg->arc * seg->radius;
}

/* Along-centre-line distance from the segment start to the position. */
static double along(const tTrkLocPos *p)
{
    return p->seg->type == TR_STR ? p->toStart : p->toStart * p->seg->radius;
}

static double curvature_ahead(const tTrkLocPos *p, double ahead)
{
    const tTrackSeg *seg = p->seg;
    double left = seg_length(seg) - along(p);
    while (ahead > left) {
        ahead -= left;
        seg = seg->next;
        left = seg_length(seg);
    }
    return seg_curvature(seg);
}

static double norm_pi(double a)
{
    while (a > M_PI) a -= 2 * M_PI;
    while (a <= -M_PI) a += 2 * M_PI;
    return a;
}

/* ------------------------------------------------------------------ messages ------- */

/* d_e, theta_e, v_x, v_y, r in the wire order. */
static void path_state(double *x, tCarElt *car)
{
    tTrkLocPos *p = &car->_trkPos;
    x[0] = p->toMiddle;
    x[1] = norm_pi((double)car->_yaw - (double)RtTrackSideTgAngleL(p));
    x[2] = car->_speed_x;
    x[3] = car->_speed_y;
    x[4] = car->_yaw_rate;
}

static void fill_state(double *x, tCarElt *car, tSituation *s)
{
    tTrkLocPos *p = &car->_trkPos;
    path_state(&x[ABFT_S_d_e], car);
    x[ABFT_S_kappa] = seg_curvature(p->seg);
    x[ABFT_S_kappa_5] = curvature_ahead(p, 5);
    x[ABFT_S_kappa_10] = curvature_ahead(p, 10);
    x[ABFT_S_kappa_20] = curvature_ahead(p, 20);
    x[ABFT_S_kappa_40] = curvature_ahead(p, 40);
    x[ABFT_S_width] = RtTrackGetWidth(p->seg, p->toStart);
    x[ABFT_S_to_left] = p->toLeft;
    x[ABFT_S_to_right] = p->toRight;
    x[ABFT_S_v_z] = car->_speed_z;
    x[ABFT_S_accel_x] = car->_accel_x;
    x[ABFT_S_accel_y] = car->pub.DynGC.acc.y;
    x[ABFT_S_damage] = car->_dammage;
    x[ABFT_S_dist_raced] = car->_distRaced;
    x[ABFT_S_dist_from_start] = p->seg->lgfromstart + along(p);
    x[ABFT_S_track_length] = track->length;
    x[ABFT_S_sim_time] = s->currentTime;
    x[ABFT_S_substeps] = (double)substeps_total;
    x[ABFT_S_step] = (double)step;
    x[ABFT_S_laps] = car->_laps;
    x[ABFT_S_car_state] = car->_state;
    x[ABFT_S_race_state] = s->_raceState;
    x[ABFT_S_engine_rpm] = car->_enginerpm;
    x[ABFT_S_gear] = car->_gear;
    x[ABFT_S_steer_cmd] = last_cmd[0];
    x[ABFT_S_accel_cmd] = last_cmd[1];
    x[ABFT_S_brake_cmd] = last_cmd[2];
    x[ABFT_S_pos_x] = car->_pos_X;
    x[ABFT_S_pos_y] = car->pub.DynGC.pos.y;
    x[ABFT_S_pos_z] = car->pub.DynGC.pos.z;
    x[ABFT_S_yaw] = car->_yaw;
    x[ABFT_S_roll] = car->_roll;
    x[ABFT_S_pitch] = car->_pitch;
    x[ABFT_S_seg_id] = p->seg->id;
    x[ABFT_S_spin_fr] = car->_wheelSpinVel(0);
    x[ABFT_S_spin_fl] = car->_wheelSpinVel(1);
    x[ABFT_S_spin_rr] = car->_wheelSpinVel(2);
    x[ABFT_S_spin_rl] = car->_wheelSpinVel(3);
    x[ABFT_S_steer_lock] = car->_steerLock;
    x[ABFT_S_fuel] = car->_fuel;
    x[ABFT_S_cur_lap_time] = car->_curLapTime;
    x[ABFT_S_last_lap_time] = car->_lastLapTime;
    x[ABFT_S_collision] = car->priv.simcollision;
    x[ABFT_S_resets] = (double)resets;
    x[ABFT_S_reset_ok] = reset_ok;
    x[ABFT_S_speed] = car->pub.speed;
    for (int i = 0; i < 5; i++) x[ABFT_S_d_e_fine + i] = fine_ok ? fine_state[i] : NAN;
}

typedef struct {
    abft_header h;
    double x[ABFT_STATE_N];
} state_msg;

typedef struct {
    abft_header h;
    double x[ABFT_REQUEST_N];
} request_msg;

static void send_msg(uint16_t kind, uint32_t seq, tCarElt *car, tSituation *s, double code)
{
    state_msg m;
    memset(&m, 0, sizeof(m));
    m.h.magic = ABFT_MAGIC;
    m.h.version = ABFT_VERSION;
    m.h.kind = kind;
    m.h.seq = seq;
    m.h.token = cfg_token;
    if (kind == ABFT_KIND_STATE && car != NULL) {
        fill_state(m.x, car, s);
    } else {
        m.x[0] = code;
    }
    /* A full socket buffer or an absent peer is not fatal here: the receive timeout is. */
    (void)send(sock, &m, sizeof(m), 0);
}

/* Wait for one valid request; exit TORCS if the Python side is gone or silent. */
static void recv_request(request_msg *req)
{
    int waited = 0;
    for (;;) {
        struct pollfd pfd = {sock, POLLIN, 0};
        int n = poll(&pfd, 1, 200);
        if (n < 0 && errno != EINTR) die("poll failed", 5);
        if (n > 0) {
            ssize_t got = recv(sock, req, sizeof(*req), 0);
            if (got == (ssize_t)sizeof(*req) && req->h.magic == ABFT_MAGIC &&
                req->h.version == ABFT_VERSION && req->h.token == cfg_token) {
                return;
            }
            continue; /* ignore malformed or foreign datagrams (and ICMP errors) */
        }
        if (getppid() != parent) die("the Python side exited; ending the race", 6);
        waited += 200;
        if (waited >= cfg_timeout_ms) die("no request from the Python side in time; ending", 4);
    }
}

/* ------------------------------------------------------------------ driving -------- */

static int auto_shift(tCarElt *car)
{
    const double SHIFT = 0.9, MARGIN = 4.0;
    if (car->_gear <= 0) return 1;
    double wr = car->_wheelRadius(2);
    double up = car->_enginerpmRedLine / car->_gearRatio[car->_gear + car->_gearOffset];
    if (car->_gear < car->_gearNb - 1 - car->_gearOffset && up * wr * SHIFT < car->_speed_x) {
        return car->_gear + 1;
    }
    if (car->_gear > 1) {
        double down = car->_enginerpmRedLine / car->_gearRatio[car->_gear + car->_gearOffset - 1];
        if (down * wr * SHIFT > car->_speed_x + MARGIN) return car->_gear - 1;
    }
    return car->_gear;
}

static double clamp(double x, double lo, double hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

static void apply(const double *x, tCarElt *car)
{
    car->ctrl.steer = (tdble)clamp(x[ABFT_R_steer], -1, 1);
    car->ctrl.accelCmd = (tdble)clamp(x[ABFT_R_accel], 0, 1);
    car->ctrl.brakeCmd = (tdble)clamp(x[ABFT_R_brake], 0, 1);
    car->ctrl.clutchCmd = (tdble)clamp(x[ABFT_R_clutch], 0, 1);
    auto_gear = x[ABFT_R_auto_gear] != 0;
    car->ctrl.gear = auto_gear ? auto_shift(car) : (int)clamp(x[ABFT_R_gear], -1, 6);
    last_cmd[0] = car->ctrl.steer;
    last_cmd[1] = car->ctrl.accelCmd;
    last_cmd[2] = car->ctrl.brakeCmd;
}

/* PLACE: restore the settled start (slot 0), then put the car at a pose on the track with
 * the drivetrain rolling without slip at that speed. */
static int place(const double *x, tCarElt *car, tSituation *s)
{
    double dist = x[ABFT_R_pose_dist];
    double d = x[ABFT_R_pose_d_e];
    double th = x[ABFT_R_pose_theta_e];
    double vx = x[ABFT_R_pose_v_x], vy = x[ABFT_R_pose_v_y], r = x[ABFT_R_pose_r];
    if (!isfinite(dist) || !isfinite(d) || !isfinite(th) || !isfinite(vx) || !isfinite(vy) ||
        !isfinite(r) || vx <= 0 || fabs(th) > 1.5) {
        return ABFT_ERR_BAD_POSE;
    }
    if (!slots[0].used) return ABFT_ERR_BAD_SLOT;
    restore_slot(&slots[0], car, s);
    tCar *c = &sim_cars[car->index];
    dist = fmod(dist, (double)track->length);
    if (dist < 0) dist += track->length;
    tTrackSeg *seg = track->seg; /* the last segment; its next is the first */
    for (int i = 0; i < track->nseg; i++) {
        seg = seg->next;
        if (dist >= seg->lgfromstart && dist < seg->lgfromstart + seg_length(seg)) break;
    }
    tTrkLocPos p;
    memset(&p, 0, sizeof(p));
    p.seg = seg;
    p.type = TR_LPOS_MAIN;
    double a = dist - seg->lgfromstart;
    p.toStart = (tdble)(seg->type == TR_STR ? a : a / seg->radius);
    p.toMiddle = (tdble)d;
    p.toRight = (tdble)(seg->width / 2 + d);
    p.toLeft = (tdble)(seg->width / 2 - d);
    if (fabs(d) > seg->width / 2 + 20) return ABFT_ERR_BAD_POSE;
    tdble X, Y;
    RtTrackLocal2Global(&p, &X, &Y, TR_TOMIDDLE);
    double yaw = norm_pi(RtTrackSideTgAngleL(&p) + th);
    double ground0 = RtTrackHeightL(&c->trkPos);
    double height = c->DynGCg.pos.z - ground0; /* settled height above the road */

    c->DynGCg.pos.x = X;
    c->DynGCg.pos.y = Y;
    c->DynGCg.pos.z = (tdble)(RtTrackHeightL(&p) + height);
    c->DynGCg.pos.az = (tdble)yaw;
    c->Cosz = cos(c->DynGCg.pos.az);
    c->Sinz = sin(c->DynGCg.pos.az);
    c->DynGCg.vel.x = (tdble)(vx * c->Cosz - vy * c->Sinz);
    c->DynGCg.vel.y = (tdble)(vx * c->Sinz + vy * c->Cosz);
    c->DynGCg.vel.z = 0;
    c->DynGCg.vel.ax = c->DynGCg.vel.ay = 0;
    c->DynGCg.vel.az = (tdble)r;
    memset(&c->DynGCg.acc, 0, sizeof(c->DynGCg.acc));
    c->DynGC = c->DynGCg;
    c->DynGC.vel.x = (tdble)vx;
    c->DynGC.vel.y = (tdble)vy;
    c->preDynGC = c->DynGC;
    RtTrackGlobal2Local(seg, c->DynGCg.pos.x, c->DynGCg.pos.y, &c->trkPos, TR_LPOS_MAIN);
    c->speed = (tdble)sqrt(vx * vx + vy * vy);

    /* Rolling without slip: each wheel spins at its longitudinal ground speed. */
    for (int i = 0; i < 4; i++) {
        tWheel *w = &c->wheel[i];
        double wx = vx - r * w->staticPos.y;
        w->spinVel = w->prespinVel = (tdble)(wx / w->radius);
        w->in.spinVel = w->spinVel;
        RtTrackGlobal2Local(c->trkPos.seg, X, Y, &w->trkPos, TR_LPOS_SEGMENT);
        car->_wheelSpinVel(i) = w->spinVel;
    }
    /* Shift the way the simulator does (ratios, inertias), then engage the clutch. */
    int gear = 1;
    tTransmission *t = &c->transmission;
    while (gear < t->gearbox.gearMax) {
        double up = car->_enginerpmRedLine / t->overallRatio[gear + 1];
        if (up * c->wheel[2].radius * 0.9 >= vx) break; /* auto_shift's band */
        gear++;
    }
    car->ctrl.gear = gear;
    if (sim_gearbox_update == NULL) return ABFT_ERR_NO_RESET;
    sim_gearbox_update(c);
    t->clutch.state = CLUTCH_RELEASED;
    t->clutch.timeToRelease = 0;
    t->clutch.transferValue = 1.0;
    t->curI = t->driveI[gear + 1];
    for (int k = 0; k < 3; k++) {
        tDifferential *df = &t->differential[k];
        if (df->outAxis[0] != NULL && df->outAxis[1] != NULL) {
            df->in.spinVel = (df->outAxis[0]->spinVel + df->outAxis[1]->spinVel) / 2 * df->ratio;
        }
    }
    double wheel_rads = (c->wheel[2].spinVel + c->wheel[3].spinVel) / 2;
    if (t->type == TRANS_FWD) wheel_rads = (c->wheel[0].spinVel + c->wheel[1].spinVel) / 2;
    double rads = wheel_rads * t->curOverallRatio;
    c->engine.rads = (tdble)clamp(rads, c->engine.tickover, c->engine.revsMax);

    /* Copy to the public car, as the simulator does at the end of each step. */
    car->pub.DynGC = c->DynGC;
    car->pub.DynGCg = c->DynGCg;
    car->pub.speed = c->speed;
    car->_trkPos = c->trkPos;
    car->_gear = t->gearbox.gear;
    car->_enginerpm = c->engine.rads;
    sgMakeCoordMat4(car->pub.posMat, car->_pos_X - car->_statGC_x,
                    car->pub.DynGC.pos.y - car->_statGC_y,
                    car->pub.DynGC.pos.z - car->_statGC_z, RAD2DEG(car->_yaw),
                    RAD2DEG(car->_roll), RAD2DEG(car->_pitch));
    sgMakeCoordMat4(c->posMat, car->_pos_X - car->_statGC_x,
                    car->pub.DynGC.pos.y - car->_statGC_y,
                    car->pub.DynGC.pos.z - car->_statGC_z, RAD2DEG(car->_yaw),
                    RAD2DEG(car->_roll), RAD2DEG(car->_pitch));
    /* No lap is gained or lost by the jump, and the lap timer restarts. */
    tReCarInfo *info = &re->_reCarInfo[car->index];
    info->prevTrkPos = c->trkPos;
    info->sTime = (tdble)s->currentTime;
    return 0;
}

static void serve(tCarElt *car, tSituation *s)
{
    static uint32_t next_seq = 0;
    send_msg(ABFT_KIND_STATE, next_seq, car, s, 0);
    for (;;) {
        request_msg req;
        recv_request(&req);
        next_seq = req.h.seq;
        int err = 0;
        switch (req.h.kind) {
        case ABFT_KIND_ACT:
            apply(req.x, car);
            step++;
            return;
        case ABFT_KIND_SAVE:
        case ABFT_KIND_RESTORE: {
            int k = (int)req.x[ABFT_R_slot];
            if (!reset_ok) err = ABFT_ERR_NO_RESET;
            else if (k < 0 || k >= ABFT_SLOTS) err = ABFT_ERR_BAD_SLOT;
            else if (req.h.kind == ABFT_KIND_RESTORE && !slots[k].used) err = ABFT_ERR_BAD_SLOT;
            else if (req.h.kind == ABFT_KIND_SAVE) save_slot(&slots[k], car, s);
            else restore_slot(&slots[k], car, s);
            break;
        }
        case ABFT_KIND_PLACE:
            err = reset_ok ? place(req.x, car, s) : ABFT_ERR_NO_RESET;
            break;
        case ABFT_KIND_END:
            send_msg(ABFT_KIND_BYE, req.h.seq, NULL, s, 0);
            die("race ended on request", 0);
            break;
        default:
            err = ABFT_ERR_BAD_REQUEST;
        }
        if (err) send_msg(ABFT_KIND_ERROR, req.h.seq, car, s, err);
        else send_msg(ABFT_KIND_STATE, req.h.seq, car, s, 0);
    }
}

/* ------------------------------------------------------------------ interface ------ */

static void init_track(int, tTrack *t, void *, void **car_parm_handle, tSituation *)
{
    track = t;
    *car_parm_handle = NULL; /* the car's own default setup */
}

static void open_socket(void)
{
    cfg_port = (int)env_long("ABFCERT_TORCS_PORT", 0);
    cfg_token = (uint32_t)env_long("ABFCERT_TORCS_TOKEN", 0);
    cfg_timeout_ms = (int)env_long("ABFCERT_TORCS_TIMEOUT_MS", 60000);
    cfg_settle_ms = (int)env_long("ABFCERT_TORCS_SETTLE_MS", 1000);
    if (cfg_port <= 0 || cfg_port > 65535) die("ABFCERT_TORCS_PORT is not set", 2);
    sock = socket(AF_INET, SOCK_DGRAM, 0);
    if (sock < 0) die("cannot create a UDP socket", 2);
    struct sockaddr_in a;
    memset(&a, 0, sizeof(a));
    a.sin_family = AF_INET;
    a.sin_port = htons((uint16_t)cfg_port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (connect(sock, (struct sockaddr *)&a, sizeof(a)) != 0) die("cannot connect the socket", 2);
    parent = getppid();
}

static void new_race(int, tCarElt *, tSituation *)
{
    open_socket();
    re = (tRmInfo *)NULL;
    void *sym = dlsym(RTLD_DEFAULT, "ReInfo");
    if (sym == NULL) die("the race engine does not export ReInfo", 2);
    re = *(tRmInfo **)sym;
    sim_gearbox_update = (gearbox_fn)sim_symbol("_Z16SimGearboxUpdateP4tCar");
}

static void hold(tCarElt *car)
{
    car->ctrl.steer = 0;
    car->ctrl.accelCmd = 0;
    car->ctrl.brakeCmd = 1;
    car->ctrl.clutchCmd = 0;
    car->ctrl.gear = 0;
}

static void drive(int, tCarElt *car, tSituation *s)
{
    substeps_since_drive = 0;
    if (re->_reSimItf.update != sim_update_wrapped) {
        sim_update_orig = re->_reSimItf.update;
        re->_reSimItf.update = sim_update_wrapped;
    }
    if (!(s->_raceState & RM_RACE_RUNNING)) { /* pre-start hold */
        hold(car);
        return;
    }
    if (!race_running_seen) {
        race_running_seen = 1;
        settle_until = s->currentTime + cfg_settle_ms / 1000.0;
    }
    if (!handshaken) {
        if (s->currentTime + 1e-9 < settle_until) { /* let the suspension settle */
            hold(car);
            return;
        }
        handshaken = 1;
        fine_ok = 0; /* the hold's commands, not a period of ours */
        sim_cars = find_sim_cars(); /* allocated by the simulator once the race starts */
        reset_ok = layout_guard(car);
        step = 0;
        if (reset_ok) save_slot(&slots[0], car, s); /* the settled start, for grid resets */
    }
    serve(car, s);
}

static int pit_cmd(int, tCarElt *, tSituation *)
{
    return ROB_PIT_IM;
}

static void end_race(int, tCarElt *, tSituation *s)
{
    if (sock >= 0) send_msg(ABFT_KIND_BYE, 0, NULL, s, 0);
}

static void shutdown_robot(int)
{
    if (sock >= 0) {
        send_msg(ABFT_KIND_BYE, 0, NULL, NULL, 0);
        close(sock);
        sock = -1;
    }
}

static int init_funcs(int index, void *pt)
{
    tRobotItf *itf = (tRobotItf *)pt;
    itf->rbNewTrack = init_track;
    itf->rbNewRace = new_race;
    itf->rbDrive = drive;
    itf->rbPitCmd = pit_cmd;
    itf->rbEndRace = end_race;
    itf->rbShutdown = shutdown_robot;
    itf->index = index;
    return 0;
}

extern "C" int abfcert(tModInfo *info)
{
    memset(info, 0, 10 * sizeof(tModInfo));
    info[0].name = strdup(ROBOT_NAME);
    info[0].desc = strdup("abfcert lock-step UDP bridge");
    info[0].fctInit = init_funcs;
    info[0].gfId = ROB_IDENT;
    info[0].index = 0;
    return 0;
}
