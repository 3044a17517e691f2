/*
 * Compiled physics substeps of huminitive-env: the per-physics-step work of
 * huminitive_env.pickplace_sim.PickPlaceSim.substep (and ArmSim.step) in C.
 *
 * Per substep, in this order (the same order and equations as the Python reference path):
 *   1. PID of paper eq. 7 at the physics rate (huminitive_env.pid.PID with its default
 *      discretisation: forward-Euler integrator, backward-Euler derivative filter on the
 *      error, conditional-integration anti-windup, integral and output clamps), on the joint
 *      angles as an identified model's sensor offsets make the PID see them; then the command
 *      (PID output, or the torque command) through the identified model's actuator chain (lag,
 *      saturation, delay; in the model's effect order) into ctrl
 *      (huminitive_env.identified_physics.IdentifiedPhysics.sensed / .actuate);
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
#define HM_MAXFX 8

/* One per-step effect of an identified model (huminitive_env.identify.effects), on n joints. */
enum { HM_FX_OFFSET = 1, HM_FX_LAG = 2, HM_FX_SATURATION = 3, HM_FX_DELAY = 4 };
typedef struct {
  int kind;
  int n;                /* joints the effect acts on */
  int col[HM_MAXJ];     /* their arm columns (index into the arm's joint vectors) */
  int midx[HM_MAXJ];    /* delay: their index among the model's joints (a buffer row's columns) */
  const double* p;      /* offset: offset [rad]; lag: alpha = dt / (T + dt); saturation: limit [N m] */
  double* y;            /* lag: filter state [N m] (n); delay: ring buffer (nbuf x nm) [N m] */
  int nbuf, mdel;       /* delay: buffer rows, whole steps of the delay */
  double fdel;          /* delay: fractional step of the delay */
  long long kdel;       /* delay: step counter (the Python state's "k", synced around each run) */
} HmFx;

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
  /* identified model (huminitive_env.identified_physics): sensor offsets before the PID, the
   * actuator chain after it. use_fx = 0: none (torque mode then leaves ctrl as the caller set it);
   * 1: the chain runs on the PID output, or on cmd while use_pid = 0, into ctrl. */
  int use_fx;
  int n_sense, n_act;
  HmFx sense[HM_MAXFX], actfx[HM_MAXFX];
  int nm;                 /* the model's joints */
  int mcol[HM_MAXJ];      /* their arm columns */
  const double* cmd;      /* torque command [N m] (arm order), used while use_pid = 0 */
} HmKernel;

static double hm_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* u: out, the PID's torque per arm joint [N m] */
static void hm_pid(const mjData* d, HmKernel* k, double* u) {
  double q[HM_MAXJ];
  for (int j = 0; j < k->nj; j++) q[j] = d->qpos[k->qadr[j]];
  for (int f = 0; f < k->n_sense; f++) { /* SensorOffset.sense: q[i] += o, effect by effect */
    const HmFx* fx = k->sense + f;
    for (int i = 0; i < fx->n; i++) q[fx->col[i]] = q[fx->col[i]] + fx->p[i];
  }
  for (int j = 0; j < k->nj; j++) {
    double e = k->target[j] - q[j];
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
    u[j] = v;
  }
}

static long long hm_mod(long long a, long long n) {
  long long r = a % n;
  return r < 0 ? r + n : r; /* Python's % */
}

/* The actuator chain of IdentifiedPhysics.actuate, in place on u (arm order). */
static void hm_actuate(HmKernel* k, double* u) {
  for (int f = 0; f < k->n_act; f++) {
    HmFx* fx = k->actfx + f;
    if (fx->kind == HM_FX_LAG) { /* ActuatorLag: y += a (u - y); u = y */
      for (int i = 0; i < fx->n; i++) {
        int c = fx->col[i];
        double y = fx->y[i] + fx->p[i] * (u[c] - fx->y[i]);
        fx->y[i] = y;
        u[c] = y;
      }
    } else if (fx->kind == HM_FX_SATURATION) { /* TorqueSaturation: np.clip(u, -L, L) */
      for (int i = 0; i < fx->n; i++) {
        int c = fx->col[i];
        double v = u[c], lim = fx->p[i];
        if (v < -lim) v = -lim;
        if (v > lim) v = lim;
        u[c] = v;
      }
    } else if (fx->kind == HM_FX_DELAY) { /* InputDelay: ring buffer of the model's joints */
      long long kk = fx->kdel, n = fx->nbuf;
      double* row = fx->y + k->nm * hm_mod(kk, n);
      for (int i = 0; i < k->nm; i++) row[i] = u[k->mcol[i]];
      const double* a = fx->y + k->nm * hm_mod(kk - fx->mdel, n);
      const double* c = fx->y + k->nm * hm_mod(kk - fx->mdel - 1, n);
      fx->kdel = kk + 1;
      double g = 1.0 - fx->fdel;
      for (int i = 0; i < fx->n; i++) {
        int mi = fx->midx[i];
        u[fx->col[i]] = g * a[mi] + fx->fdel * c[mi];
      }
    }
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
    if (k->use_pid || k->use_fx) {
      double u[HM_MAXJ];
      if (k->use_pid) {
        hm_pid(d, k, u);
      } else {
        for (int j = 0; j < k->nj; j++) u[j] = k->cmd[j];
      }
      if (k->use_fx) hm_actuate(k, u);
      for (int j = 0; j < k->nj; j++) d->ctrl[k->act[j]] = u[j];
    }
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
