/*
 * human_body: the seated occupant reduced from the 3D FE model (Craig-Bampton).
 *
 *   M q'' + (zeta C1 + beta K + C_s) q' + (K + K_s) q = Bf f - M Q a_floor
 *
 * q = interface coordinates (x, z, pitch of cushion, backrest, headrest, feet, hands) then
 * fixed-interface modal coordinates, taken RELATIVE to the floor's rigid motion Q u_floor (Q =
 * rigid kinematics of each interface point; the floor is given at the seat mount, the origin).
 * The floor thus drives the dynamics only through its acceleration, so the stiff supports do not
 * see a held floor position. M^-1, K, C1 and the sensor rows come from the build
 * (human_body_data.h). The supports (feet on the pedals, hands on the wheel, optional ISO 5982
 * rig at the cushion) are spring-dampers to the floor. This file mirrors
 * models/human_model.py HumanModel.state_space.
 *
 * States x = [q, q'] are stepped exactly by lti.c (first-order hold when input derivatives
 * are set). Absolute contact-point motion = relative + floor (feedthrough of the floor motion
 * only), support loads have no feedthrough, sensor accelerations depend on the contact forces.
 */
#include <stdlib.h>
#include <string.h>

#include "human_body_data.h"
#include "lti.h"
#include "model.h"

#define N HB_NDOF
#define NX (2 * HB_NDOF)
#define NU 18      /* 9 contact forces; floor x z pitch, vx vz vpitch, ax az apitch */
#define U_POS 9
#define U_VEL 12
#define U_ACC 15
#define NSUP 3     /* pedal, wheel, rig */

typedef struct {
    LtiCache *lti;
    double *A, *B;                  /* continuous system, NX*NX and NX*NU */
    double acc_q[2 * HB_NSENSORS][N];   /* sensor acceleration rows: S (-M^-1 K_tot) */
    double acc_v[2 * HB_NSENSORS][N];   /* S (-M^-1 C_tot) */
    double acc_u[2 * HB_NSENSORS][9];   /* S M^-1 Bf */
    double rigid_disp[2 * HB_NSENSORS][3];  /* S Q: sensor motion for a rigid floor motion */
    double k[NSUP][3], c[NSUP][3];      /* support stiffness/damping in x, z, pitch */
    /* work arrays of derive(): K + K_s, C, input matrix and their products with M^-1 */
    double Ktot[N * N], Ctot[N * N], Bu[N * NU], MK[N * N], MC[N * N], MB[N * NU];
} HumanData;

#define NIF 5      /* interfaces: cushion, backrest, headrest, feet, hands */
static const double IF_POINT[NIF][2] = {{HB_CUSHION_X, HB_CUSHION_Z}, {HB_BACKREST_X, HB_BACKREST_Z},
                                        {HB_HEADREST_X, HB_HEADREST_Z}, {HB_FEET_X, HB_FEET_Z},
                                        {HB_HANDS_X, HB_HANDS_Z}};
/* supports attach at interfaces: pedal -> feet, wheel -> hands, rig -> cushion */
static const int SUPPORT_IF[NSUP] = {3, 4, 0};
#define SUPPORT_DOF(s) (3 * SUPPORT_IF[s])

/* floor (x, z, pitch) at the mount -> motion at point (px, pz) in axis a */
static void floor_kinematics(const double *p, int a, double L[3]) {
    L[0] = (a == 0) ? 1.0 : 0.0;
    L[1] = (a == 1) ? 1.0 : 0.0;
    L[2] = (a == 0) ? p[1] : (a == 1) ? -p[0] : 1.0;
}

static void gather_inputs(const ModelInstance *inst, const double *v, double u[NU]) {
    static const int idx[NU] = {
        IDX_cushion_Fx, IDX_cushion_Fz, IDX_cushion_My, IDX_backrest_Fx, IDX_backrest_Fz,
        IDX_backrest_My, IDX_headrest_Fx, IDX_headrest_Fz, IDX_headrest_My, IDX_floor_x,
        IDX_floor_z, IDX_floor_pitch, IDX_floor_vx, IDX_floor_vz, IDX_floor_vpitch,
        IDX_floor_ax, IDX_floor_az, IDX_floor_apitch};
    int j;
    (void)inst;
    for (j = 0; j < NU; j++) u[j] = v[idx[j]];
}

static ModelStatus derive(ModelInstance *inst) {
    HumanData *d = (HumanData *)inst->model_data;
    const double *r = inst->r;
    double *Ktot = d->Ktot, *Ctot = d->Ctot, *Bu = d->Bu, *MK = d->MK, *MC = d->MC, *MB = d->MB;
    int i, j, l, s, a;
    /* parameter ranges are enforced by the runtime (min/max); cross-checks here */
    if (r[IDX_rig_stiffness] > 0.0 && r[IDX_rig_rotational_stiffness] <= 0.0) {
        log_error(inst, "parameter 'rig_rotational_stiffness' must be > 0 when the rig is on "
                        "(rig_stiffness = %g): a seat that does not hold pitch lets the body topple",
                  r[IDX_rig_stiffness]);
        return MODEL_ERROR;
    }
    d->k[0][0] = d->k[0][1] = r[IDX_pedal_stiffness];
    d->c[0][0] = d->c[0][1] = r[IDX_pedal_damping];
    d->k[1][0] = d->k[1][1] = r[IDX_wheel_stiffness];
    d->c[1][0] = d->c[1][1] = r[IDX_wheel_damping];
    d->k[0][2] = d->c[0][2] = d->k[1][2] = d->c[1][2] = 0.0;  /* ankle and grip rotate freely */
    d->k[2][0] = d->k[2][1] = r[IDX_rig_stiffness];
    d->c[2][0] = d->c[2][1] = r[IDX_rig_damping];
    d->k[2][2] = r[IDX_rig_rotational_stiffness];
    d->c[2][2] = r[IDX_rig_rotational_damping];

    for (i = 0; i < N * N; i++) {
        Ktot[i] = HB_K[i];
        Ctot[i] = r[IDX_damping_ratio] * HB_C1[i] + r[IDX_stiffness_damping] * HB_K[i];
    }
    memset(Bu, 0, sizeof(d->Bu));
    for (j = 0; j < 3; j++)         /* contact forces act on their interface coordinates */
        for (a = 0; a < 3; a++) Bu[(HB_IDX_CUSHION + 3 * j + a) * NU + 3 * j + a] = 1.0;
    for (s = 0; s < NSUP; s++) {
        for (a = 0; a < 3; a++) {
            const int q = SUPPORT_DOF(s) + a;
            Ktot[q * N + q] += d->k[s][a];
            Ctot[q * N + q] += d->c[s][a];
        }
    }
    /* MK = M^-1 Ktot, MC = M^-1 Ctot, MB = M^-1 Bu (Bu: contact forces only here) */
    for (i = 0; i < N; i++) {
        for (j = 0; j < N; j++) {
            double sk = 0.0, sc = 0.0;
            for (l = 0; l < N; l++) {
                sk += HB_MINV[i * N + l] * Ktot[l * N + j];
                sc += HB_MINV[i * N + l] * Ctot[l * N + j];
            }
            MK[i * N + j] = sk;
            MC[i * N + j] = sc;
        }
        for (j = 0; j < NU; j++) {
            double sb = 0.0;
            for (l = 0; l < N; l++) sb += HB_MINV[i * N + l] * Bu[l * NU + j];
            MB[i * NU + j] = sb;
        }
    }
    memset(d->A, 0, sizeof(double) * NX * NX);
    memset(d->B, 0, sizeof(double) * NX * NU);
    for (i = 0; i < N; i++) {
        d->A[i * NX + N + i] = 1.0;
        for (j = 0; j < N; j++) {
            d->A[(N + i) * NX + j] = -MK[i * N + j];
            d->A[(N + i) * NX + N + j] = -MC[i * N + j];
        }
        for (j = 0; j < 9; j++) d->B[(N + i) * NU + j] = MB[i * NU + j];
    }
    /* floor acceleration: M^-1 (-M Q) = -Q on the interface coordinates, 0 on the modes */
    for (j = 0; j < NIF; j++)
        for (a = 0; a < 3; a++) {
            double L[3];
            floor_kinematics(IF_POINT[j], a, L);
            for (l = 0; l < 3; l++) d->B[(N + 3 * j + a) * NU + U_ACC + l] = -L[l];
        }
    for (s = 0; s < 2 * HB_NSENSORS; s++) {
        const double *S = HB_SENSOR_ROWS[s];
        for (j = 0; j < N; j++) {
            double sq = 0.0, sv = 0.0;
            for (l = 0; l < N; l++) {
                sq -= S[l] * MK[l * N + j];
                sv -= S[l] * MC[l * N + j];
            }
            d->acc_q[s][j] = sq;
            d->acc_v[s][j] = sv;
        }
        for (j = 0; j < 9; j++) {
            double sb = 0.0;
            for (l = 0; l < N; l++) sb += S[l] * MB[l * NU + j];
            d->acc_u[s][j] = sb;
        }
    }
    for (s = 0; s < 2 * HB_NSENSORS; s++)
        for (l = 0; l < 3; l++) {
            double sum = 0.0;
            for (j = 0; j < NIF; j++)
                for (a = 0; a < 3; a++) {
                    double L[3];
                    floor_kinematics(IF_POINT[j], a, L);
                    sum += HB_SENSOR_ROWS[s][3 * j + a] * L[l];
                }
            d->rigid_disp[s][l] = sum;
        }
    if (d->lti == NULL) d->lti = lti_cache_new(NX, NU, d->A, d->B);
    else if (lti_cache_set_system(d->lti, d->A, d->B) != 0) d->lti = NULL;
    if (d->lti == NULL) {
        log_error(inst, "out of memory building the state-space model");
        return MODEL_ERROR;
    }
    inst->r[IDX_body_mass] = HB_BODY_MASS;
    return MODEL_OK;
}

ModelStatus model_instantiate(ModelInstance *inst) {
    HumanData *d = (HumanData *)calloc(1, sizeof(HumanData));
    if (!d) return MODEL_ERROR;
    d->A = (double *)calloc(NX * NX, sizeof(double));
    d->B = (double *)calloc(NX * NU, sizeof(double));
    inst->model_data = d;
    if (!d->A || !d->B) return MODEL_ERROR;
    inst->model_state = NULL;
    inst->model_state_size = 0;
    return MODEL_OK;
}

void model_free(ModelInstance *inst) {
    HumanData *d = (HumanData *)inst->model_data;
    if (!d) return;
    lti_cache_free(d->lti);
    free(d->A);
    free(d->B);
    free(d);
    inst->model_data = NULL;
}

void model_outputs(ModelInstance *inst) {
    HumanData *d = (HumanData *)inst->model_data;
    double *r = inst->r;
    const double *q = inst->x, *v = inst->x + N;
    double u[NU], load[NSUP][3], tot[3] = {0.0, 0.0, 0.0};
    int s, a, l, j;
    static const int out_motion[3][6] = {
        {IDX_cushion_x, IDX_cushion_z, IDX_cushion_pitch, IDX_cushion_vx, IDX_cushion_vz,
         IDX_cushion_vpitch},
        {IDX_backrest_x, IDX_backrest_z, IDX_backrest_pitch, IDX_backrest_vx, IDX_backrest_vz,
         IDX_backrest_vpitch},
        {IDX_headrest_x, IDX_headrest_z, IDX_headrest_pitch, IDX_headrest_vx, IDX_headrest_vz,
         IDX_headrest_vpitch}};
    static const int out_sensor[HB_NSENSORS][4] = {
        {IDX_head_ax, IDX_head_az, IDX_head_x, IDX_head_z},
        {IDX_chest_ax, IDX_chest_az, IDX_chest_x, IDX_chest_z},
        {IDX_waist_ax, IDX_waist_az, IDX_waist_x, IDX_waist_z},
        {IDX_upper_arm_ax, IDX_upper_arm_az, IDX_upper_arm_x, IDX_upper_arm_z},
        {IDX_lower_arm_ax, IDX_lower_arm_az, IDX_lower_arm_x, IDX_lower_arm_z},
        {IDX_thigh_ax, IDX_thigh_az, IDX_thigh_x, IDX_thigh_z},
        {IDX_leg_ax, IDX_leg_az, IDX_leg_x, IDX_leg_z}};
    gather_inputs(inst, r, u);
    for (j = 0; j < 3; j++)      /* absolute contact motion = relative + rigid floor motion */
        for (a = 0; a < 3; a++) {
            double L[3], pos = 0.0, vel = 0.0;
            floor_kinematics(IF_POINT[j], a, L);
            for (l = 0; l < 3; l++) {
                pos += L[l] * u[U_POS + l];
                vel += L[l] * u[U_VEL + l];
            }
            r[out_motion[j][a]] = q[3 * j + a] + pos;
            r[out_motion[j][3 + a]] = v[3 * j + a] + vel;
        }
    /* load of the occupant on each support: k q_rel + c q_rel' */
    for (s = 0; s < NSUP; s++) {
        const double *p = IF_POINT[SUPPORT_IF[s]];
        for (a = 0; a < 3; a++)
            load[s][a] = d->k[s][a] * q[SUPPORT_DOF(s) + a] + d->c[s][a] * v[SUPPORT_DOF(s) + a];
        tot[0] += load[s][0];
        tot[1] += load[s][1];
        tot[2] += p[1] * load[s][0] - p[0] * load[s][1] + load[s][2];
    }
    r[IDX_pedal_Fx] = load[0][0];
    r[IDX_pedal_Fz] = load[0][1];
    r[IDX_wheel_Fx] = load[1][0];
    r[IDX_wheel_Fz] = load[1][1];
    r[IDX_rig_Fx] = -load[2][0];   /* the rig's force on the occupant */
    r[IDX_rig_Fz] = -load[2][1];
    r[IDX_rig_My] = -load[2][2];
    r[IDX_floor_Fx] = tot[0];
    r[IDX_floor_Fz] = tot[1];
    r[IDX_floor_My] = tot[2];
    for (s = 0; s < HB_NSENSORS; s++) {
        double acc[2];
        for (a = 0; a < 2; a++) {
            const int row = 2 * s + a;
            const double sum = lti_dot(d->acc_q[row], q, N) + lti_dot(d->acc_v[row], v, N) +
                               lti_dot(d->acc_u[row], u, 9);
            const double disp = lti_dot(HB_SENSOR_ROWS[row], q, N);
            acc[a] = sum;
            r[out_sensor[s][2 + a]] = disp + d->rigid_disp[row][0] * u[U_POS] +
                                      d->rigid_disp[row][1] * u[U_POS + 1] +
                                      d->rigid_disp[row][2] * u[U_POS + 2];
        }
        r[out_sensor[s][0]] = acc[0];
        r[out_sensor[s][1]] = acc[1];
    }
}

ModelStatus model_initialize(ModelInstance *inst) {
    ModelStatus st = derive(inst);
    if (st != MODEL_OK) return st;
    memset(inst->x, 0, sizeof(double) * NX);   /* start at the static equilibrium */
    model_outputs(inst);
    return MODEL_OK;
}

ModelStatus model_parameters_changed(ModelInstance *inst) { return derive(inst); }

ModelStatus model_do_step(ModelInstance *inst, double t, double h) {
    HumanData *d = (HumanData *)inst->model_data;
    double u[NU], udot[NU];
    int j, ramp = 0;
    (void)t;
    gather_inputs(inst, inst->r, u);
    gather_inputs(inst, inst->rdot, udot);
    for (j = 0; j < NU; j++) ramp |= (udot[j] != 0.0);
    if (lti_cache_step(d->lti, h, inst->x, u, ramp ? udot : NULL) != 0) {
        log_error(inst, "discretisation failed for step size h = %g s", h);
        return MODEL_ERROR;
    }
    model_outputs(inst);
    return MODEL_OK;
}
