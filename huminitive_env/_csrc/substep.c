/*
 * Compiled physics substeps of huminitive-env: the per-physics-step work of
 * huminitive_env.pickplace_sim.PickPlaceSim.substep (and ArmSim.step) in C.
 *
 * Per substep, in this order (the same order and equations as the Python reference path):
 *   1. PID of paper eq. 7 at the physics rate (huminitive_env.pid.PID with its default
 *      discretisation: forward-Euler integrator, backward-Euler derivative filter on the
 *      error, conditional-integration anti-windup, integral and output clamps);
 *   2. joint dry-friction bound  tau_c + (tau_brk - tau_c) exp(-c_tr |qd|) [+ mu r |F_joint|]
 *      -> dof_frictionloss (the load term only when some joint is a pin joint: |F_joint| from
 *      mj_rnePostConstraint on the state the previous mj_step evaluated, a one-step lag);
 *   3. gripper: eq. 6 pad-pair friction  mu s max(N, N_floor)^(m-1)  and the Rf interface force;
 *   4. mechanical work of the arm torques;
 *   5. mj_step;
 *   6. damage monitor of the active object (peak contact normal force, deepest penetration).
 *
 * The caller (huminitive_env/fast_step.py) owns every array; this file only reads and writes
 * them through the HmKernel struct. It is loaded with ctypes; the module init below exists so
 * that setuptools builds and installs it as an ordinary extension.
 */
#include <Python.h> /* first, as Python requires; it also defines _POSIX_C_SOURCE (clock_gettime) */

#include <math.h>
#include <string.h>
#include <time.h>

#include <mujoco/mujoco.h>

#define HM_MAXJ 8
#define HM_NPAD 3

typedef struct {
  /* arm joints */
  int nj;
  int qadr[HM_MAXJ], dof[HM_MAXJ], act[HM_MAXJ];
  /* PID (gains and state arrays shared with the Python PID object) */
  int use_pid, anti_windup;
  const double *target, *kp, *ki_dt, *a, *b, *umax, *umin, *int_hi, *int_lo;
  double *x, *d, *s_prev;
  /* joint friction (tc and mur are the wear-scaled arrays of the Python applier) */
  const double *tc, *dtau, *neg_ct;
  int use_load;           /* 1: add the load-dependent Coulomb term mur |F_joint| */
  int body[HM_MAXJ];      /* child body of each joint (its cfrc_int is the transmitted force) */
  const double* mur;      /* mu * r_pin [m], 0 on constant-parameter joints */
  double* reaction;       /* out: |F_joint| used for the bound [N] (shared with Python) */
  /* gripper (use_gripper = 0 for the bare arm) */
  int use_gripper;
  int touch_adr[HM_NPAD], pair[HM_NPAD], pad_body[HM_NPAD], pad_site[HM_NPAD];
  const double *mu_s, *mexp, *rf;
  double* rf_applied; /* 4 x 3: Rf forces now in xfrc_applied (object, pads); shared with Python */
  double n_floor;
  int object_body, object_geom;
  /* outputs */
  double work_j, peak_force_n, max_depth_m;
  /* benchmark: when timing != 0, wall time spent inside mj_step is added to mjstep_s */
  int timing;
  double mjstep_s;
} HmKernel;

static double hm_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void hm_pid(const mjModel* m, mjData* d, HmKernel* k) {
  for (int j = 0; j < k->nj; j++) {
    double e = k->target[j] - d->qpos[k->qadr[j]];
    k->d[j] = k->a[j] * k->d[j] + k->b[j] * (e - k->s_prev[j]);
    k->s_prev[j] = e;
    double inc = k->ki_dt[j] * e;
    double v = k->kp[j] * e + k->x[j] + k->d[j];
    if (k->anti_windup && fabs(v) > k->umax[j] && inc * v > 0.0) inc = 0.0;
    double x = k->x[j] + inc;
    if (x > k->int_hi[j]) x = k->int_hi[j];
    if (x < k->int_lo[j]) x = k->int_lo[j];
    k->x[j] = x;
    if (v > k->umax[j]) v = k->umax[j];
    if (v < k->umin[j]) v = k->umin[j];
    d->ctrl[k->act[j]] = v;
  }
}

static void hm_friction(mjModel* m, mjData* d, const HmKernel* k) {
  if (k->use_load) {
    /* same arithmetic, in the same order, as JointFrictionApplier.update */
    mj_rnePostConstraint(m, d);
    for (int j = 0; j < k->nj; j++) {
      int dof = k->dof[j];
      const mjtNum* f = d->cfrc_int + 6 * k->body[j];
      double s = f[3] * f[3] + f[4] * f[4];
      s += f[5] * f[5];
      double fn = sqrt(s);
      k->reaction[j] = fn;
      double b = k->tc[j] + k->dtau[j] * exp(k->neg_ct[j] * fabs(d->qvel[dof]));
      m->dof_frictionloss[dof] = b + k->mur[j] * fn;
    }
    return;
  }
  for (int j = 0; j < k->nj; j++) {
    int dof = k->dof[j];
    m->dof_frictionloss[dof] = k->tc[j] + k->dtau[j] * exp(k->neg_ct[j] * fabs(d->qvel[dof]));
  }
}

static void hm_gripper(mjModel* m, mjData* d, const HmKernel* k) {
  int touching = 0;
  for (int i = 0; i < HM_NPAD; i++) {
    double n = d->sensordata[k->touch_adr[i]];
    double mu = k->mu_s[i] * pow(n > k->n_floor ? n : k->n_floor, k->mexp[i]);
    m->pair_friction[5 * k->pair[i] + 0] = mu;
    m->pair_friction[5 * k->pair[i] + 1] = mu;
    touching |= n > 0.0;
  }
  int ob = k->object_body;
  double nf[4][3] = {{0}};
  if (touching) {
    /* centre-of-mass velocities from the current qvel (cvel is one step old), as gripper.py */
    mj_markStack(d);
    mjtNum* jacp = mj_stackAllocNum(d, 3 * m->nv);
    mjtNum v_obj[3], v_pad[3];
    mj_jacBodyCom(m, d, jacp, NULL, ob);
    mju_mulMatVec(v_obj, jacp, d->qvel, 3, m->nv);
    for (int i = 0; i < HM_NPAD; i++) {
      if (!(d->sensordata[k->touch_adr[i]] > 0.0)) continue;
      mj_jacBodyCom(m, d, jacp, NULL, k->pad_body[i]);
      mju_mulMatVec(v_pad, jacp, d->qvel, 3, m->nv);
      const mjtNum* R = d->site_xmat + 9 * k->pad_site[i];
      double nrm[3] = {R[0], R[3], R[6]}; /* site x axis = pad normal */
      double v[3];
      for (int c = 0; c < 3; c++) v[c] = v_obj[c] - v_pad[c];
      double vn = nrm[0] * v[0] + nrm[1] * v[1] + nrm[2] * v[2];
      for (int c = 0; c < 3; c++) {
        double f = -k->rf[i] * (v[c] - nrm[c] * vn);
        nf[0][c] += f;
        nf[1 + i][c] = -f;
      }
    }
    mj_freeStack(d);
  }
  /* add the change only, so forces a user put in xfrc_applied are kept */
  for (int c = 0; c < 3; c++) {
    d->xfrc_applied[6 * ob + c] += nf[0][c] - k->rf_applied[c];
    for (int i = 0; i < HM_NPAD; i++)
      d->xfrc_applied[6 * k->pad_body[i] + c] += nf[1 + i][c] - k->rf_applied[3 * (1 + i) + c];
  }
  for (int r = 0; r < 4; r++)
    for (int c = 0; c < 3; c++) k->rf_applied[3 * r + c] = nf[r][c];
}

static void hm_monitor(const mjData* d, HmKernel* k) {
  for (int c = 0; c < d->ncon; c++) {
    const mjContact* con = d->contact + c;
    if (con->geom[0] != k->object_geom && con->geom[1] != k->object_geom) continue;
    if (con->efc_address >= 0) {
      double f = d->efc_force[con->efc_address];
      if (f > k->peak_force_n) k->peak_force_n = f;
    }
    if (-con->dist > k->max_depth_m) k->max_depth_m = -con->dist;
  }
}

/* Run n physics substeps. Returns 0, or -1 if the kernel was built for another MuJoCo. */
int hm_substeps(mjModel* m, mjData* d, HmKernel* k, int n) {
  if (mj_version() != mjVERSION_HEADER) return -1;
  double dt = m->opt.timestep;
  for (int s = 0; s < n; s++) {
    if (k->use_pid) hm_pid(m, d, k);
    hm_friction(m, d, k);
    if (k->use_gripper) hm_gripper(m, d, k);
    double p = 0.0;
    for (int j = 0; j < k->nj; j++) p += fabs(d->ctrl[k->act[j]] * d->qvel[k->dof[j]]);
    k->work_j += dt * p;
    if (k->timing) {
      double t0 = hm_now();
      mj_step(m, d);
      k->mjstep_s += hm_now() - t0;
    } else {
      mj_step(m, d);
    }
    if (k->use_gripper) hm_monitor(d, k);
  }
  return 0;
}

/* Observation of huminitive_env.envs.pick_place.PickPlaceEnv (its docstring table) and the
 * task quantities of PickPlaceEnv._task, at the current qpos (mj_kinematics first). */
typedef struct {
  int nq_obs, nv_obs;
  int qpos_src[24], qpos_dst[24], qvel_src[24], qvel_dst[24];
  int touch_adr[HM_NPAD];
  int target_site, tool_site, object_body, object_dofadr;
  int use_target; /* 1: obs 8-11 are the PID targets, 0: the joint angles */
  const double* target;
  double rest_z, object_id;
  double grasp_force_n;
} HmObserver;

void hm_observe(const mjModel* m, mjData* d, const HmObserver* o, double* obs, double* task) {
  mj_kinematics(m, d);
  for (int i = 0; i < o->nq_obs; i++) obs[o->qpos_dst[i]] = d->qpos[o->qpos_src[i]];
  for (int i = 0; i < o->nv_obs; i++) obs[o->qvel_dst[i]] = d->qvel[o->qvel_src[i]];
  for (int j = 0; j < 4; j++) obs[8 + j] = o->use_target ? o->target[j] : obs[j];
  double pad_max = -1e300;
  int n_pressing = 0;
  for (int i = 0; i < HM_NPAD; i++) {
    double f = d->sensordata[o->touch_adr[i]];
    obs[24 + i] = f;
    if (f > pad_max) pad_max = f;
    n_pressing += f > o->grasp_force_n;
  }
  const mjtNum* tgt = d->site_xpos + 3 * o->target_site;
  const mjtNum* tool = d->site_xpos + 3 * o->tool_site;
  for (int c = 0; c < 3; c++) {
    obs[40 + c] = tgt[c];
    obs[43 + c] = tgt[c] - obs[27 + c];
    obs[46 + c] = tool[c];
    obs[49 + c] = obs[27 + c] - tool[c];
  }
  obs[52] = o->object_id;
  const mjtNum* x = d->xpos + 3 * o->object_body;
  const mjtNum* v = d->qvel + o->object_dofadr;
  double dx = x[0] - tool[0], dy = x[1] - tool[1], dz = x[2] - tool[2];
  task[0] = x[2] - o->rest_z;                                   /* height */
  task[1] = hypot(x[0] - tgt[0], x[1] - tgt[1]);                /* placement error */
  task[2] = sqrt(dx * dx + dy * dy + dz * dz);                  /* tool distance */
  task[3] = pad_max;
  task[4] = (double)n_pressing;
  task[5] = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);      /* object speed */
}

int hm_observer_size(void) { return (int)sizeof(HmObserver); }

int hm_header_version(void) { return mjVERSION_HEADER; }
int hm_kernel_size(void) { return (int)sizeof(HmKernel); }

static struct PyModuleDef hm_module = {PyModuleDef_HEAD_INIT, "_substep",
                                       "C kernel loaded with ctypes by huminitive_env.fast_step", -1, NULL};
PyMODINIT_FUNC PyInit__substep(void) { return PyModule_Create(&hm_module); }
