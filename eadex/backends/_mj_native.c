/* The MuJoCo backend's per-step reads in C (eadex/backends/_mj_native.py builds and loads this).

   Two functions, each the C form of a numpy pass in eadex/backends/mujoco_backend.py that cost
   1.7-6.5 us per numpy call at one env (benchmarks/README.md):

   eadex_step     nstep mj_step of one env; a control step is one call, or one per substep while
                  object assistance is on (first / last mark its ends). At its end: mj_kinematics,
                  the copies of qpos, qvel, xpos, xquat into the backend's batched rows, and the
                  env's divergence flag (MuJoCo's bad-qpos/qvel/qacc warning counters moved since
                  the control step's first call, or a qpos/qvel entry non-finite or above
                  max_qpos / max_qvel: the rule of eadex.backends.base.exploded, its limits passed
                  in).
   eadex_contacts the contact report of envs: per (env, row body, target column) the summed normal
                  force in the world frame and the |force|-weighted contact position, from the
                  solver's efc_force (what mj_contactForce reports first; pyramidal cones: the sum of
                  the 2(dim-1) facet forces). The sums run in the numpy path's order, so the two agree
                  bit for bit (tests/test_mujoco_native.py).

   An error MuJoCo raises inside a call (mju_error: e.g. its arena full) does not end the process,
   as MuJoCo's default handler would: a thread-local log handler, installed around the call as the
   Python bindings do around theirs, jumps back, the function returns 1 and eadex_error() gives the
   message (the bindings raise mujoco.FatalError there; the backend raises it too). Other messages
   go on to the handler that was active.

   No allocation, no Python, no state beyond the thread-local error message: safe to call from
   several threads on different MjData (the caller's pool releases the GIL through ctypes).
   Units: SI, quaternions wxyz. */

#include <math.h>
#include <setjmp.h>
#include <stdio.h>
#include <string.h>

#include <mujoco/mujoco.h>

/* exported by libmujoco; what the Python bindings use to catch mju_error per thread */
mjfLogHandler _mjPRIVATE_setTlsLogHandler(mjfLogHandler handler);
mjfLogHandler _mjPRIVATE_getGlobalLogHandler(void);

static _Thread_local jmp_buf err_jump;
static _Thread_local char err_msg[1200];
static _Thread_local mjfLogHandler err_forward;

static void on_message(const mjLogMessage* msg) {
  if (msg->level != mjLOG_ERROR) {
    if (err_forward != NULL) err_forward(msg);
    return;
  }
  snprintf(err_msg, sizeof(err_msg), "%s: %s", msg->func != NULL ? msg->func : "mujoco", msg->subject);
  longjmp(err_jump, 1);
}

/* the message of this thread's last failed call */
const char* eadex_error(void) { return err_msg; }

static const int BAD_WARNINGS[3] = {mjWARN_BADQPOS, mjWARN_BADQVEL, mjWARN_BADQACC};

static int bad_count(const mjData* d) {
  int s = 0;
  for (int k = 0; k < 3; k++) s += d->warning[BAD_WARNINGS[k]].number;
  return s;
}

/* 1 if some entry of x (n) is non-finite or |x| > lim (NaN compares false: it fails too). */
static int over(const mjtNum* x, int n, mjtNum lim) {
  for (int i = 0; i < n; i++) {
    if (!(fabs(x[i]) <= lim)) return 1;
  }
  return 0;
}

static int step_body(const mjModel* m, mjData* d, mjtNum* qpos, mjtNum* qvel, mjtNum* xpos,
                     mjtNum* xquat, int* bad_before, unsigned char* diverged, int nstep, int first,
                     int last, mjtNum max_qpos, mjtNum max_qvel) {
  if (first) *bad_before = bad_count(d);
  for (int k = 0; k < nstep; k++) mj_step(m, d);
  if (!last) return 0;
  mj_kinematics(m, d);
  memcpy(qpos, d->qpos, sizeof(mjtNum) * m->nq);
  memcpy(qvel, d->qvel, sizeof(mjtNum) * m->nv);
  memcpy(xpos, d->xpos, sizeof(mjtNum) * 3 * m->nbody);
  memcpy(xquat, d->xquat, sizeof(mjtNum) * 4 * m->nbody);
  *diverged = (unsigned char)(bad_count(d) != *bad_before || over(d->qpos, m->nq, max_qpos) ||
                              over(d->qvel, m->nv, max_qvel));
  return 0;
}

/* nstep mj_step of one env (the env's MjData d and its rows of the batched arrays first, as the
   backend keeps them per env). first: record its warning count (the start of a control step); last:
   the end of the control step (kinematics, copies, divergence since the recorded count). Returns 0,
   or 1 when MuJoCo raised an error (eadex_error). */
int eadex_step(const mjModel* m, mjData* d, mjtNum* qpos, mjtNum* qvel, mjtNum* xpos, mjtNum* xquat,
               int* bad_before, unsigned char* diverged, int nstep, int first, int last,
               mjtNum max_qpos, mjtNum max_qvel) {
  mjfLogHandler prev = _mjPRIVATE_setTlsLogHandler(on_message);
  err_forward = prev != NULL ? prev : _mjPRIVATE_getGlobalLogHandler();
  volatile int status = 1; /* volatile: it must survive the longjmp */
  if (setjmp(err_jump) == 0) {
    status = step_body(m, d, qpos, qvel, xpos, xquat, bad_before, diverged, nstep, first, last,
                       max_qpos, max_qvel);
  }
  _mjPRIVATE_setTlsLogHandler(prev);
  return status;
}

/* The normal force of contact c (cone as the model says). */
static mjtNum normal_force(const mjModel* m, const mjData* d, const mjContact* c) {
  int adr = c->efc_address;
  if (m->opt.cone == mjCONE_ELLIPTIC) return d->efc_force[adr];
  int nrow = c->dim > 1 ? 2 * (c->dim - 1) : 1;
  mjtNum s = 0;
  for (int k = 0; k < nrow; k++) s += d->efc_force[adr + k];
  return s;
}

/* force, wpos: (n, nb, nt, 3), wsum: (n, nb, nt), all zeroed by the caller. row (ngeom,): the
   report row of a geom's body or -1; col (ngeom,): the target column of a geom or -1. Pass 1 adds
   the force on geom[1] (row of geom[1], column of geom[0]), pass 2 the opposite force on geom[0]. */
int eadex_contacts(const mjModel* m, mjData* const* datas, int n, const int* row, const int* col,
                   int nb, int nt, mjtNum* force, mjtNum* wpos, mjtNum* wsum) {
  for (int e = 0; e < n; e++) {
    const mjData* d = datas[e];
    for (int pass = 0; pass < 2; pass++) {
      int body_side = pass == 0 ? 1 : 0;
      mjtNum sgn = pass == 0 ? 1.0 : -1.0;
      for (int i = 0; i < d->ncon; i++) {
        const mjContact* c = d->contact + i;
        int gb = c->geom[body_side], go = c->geom[1 - body_side];
        if (c->efc_address < 0 || gb < 0 || go < 0) continue;
        int r = row[gb], t = col[go];
        if (r < 0 || t < 0) continue;
        mjtNum f = normal_force(m, d, c);
        mjtNum sf = sgn * f, af = fabs(f);
        int cell = (e * nb + r) * nt + t;
        for (int k = 0; k < 3; k++) {
          force[3 * cell + k] += sf * c->frame[k];
          wpos[3 * cell + k] += af * c->pos[k];
        }
        wsum[cell] += af;
      }
    }
  }
  int size = n * nb * nt;
  for (int cell = 0; cell < size; cell++) {
    if (wsum[cell] > 0) {
      for (int k = 0; k < 3; k++) wpos[3 * cell + k] /= wsum[cell];
    }
  }
  return 0;
}
