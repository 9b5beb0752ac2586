/* The paper scenario's closed loop in C: a reference for the speed of the compiled Python loop.
 *
 * The same computation as ssmr_study.closed_loop.run_law for config/paper_gamma8.yaml-like
 * runs: the continuous law of ssmr_control/law.py (_law, kappa_of, law_advance; no extension
 * on: psi0_from_error, initial rotation, dead band and goal hold all off), the kinematic plant
 * of ssmr_sim/plant.py with exact Coulomb friction (kinematic_step, pose_delta, _cs) and
 * ssmr_sim/friction.py (axle_breakpoints, coulomb_next), no driver condition (the zero-order
 * hold). Every operation in the order the Python source does it, so that with IEEE semantics
 * (-O2 -ffp-contract=off, no -ffast-math) and the same libm the rows are equal to the bit
 * (test/test_c_reference.py checks every column of every row).
 *
 * It is not a second source of the equations for the robot: nothing runs it but the benchmark
 * (bench/bench_core.py) and its test. Built as a shared library and called through ctypes
 * (bench/c_reference/__init__.py), so that it is timed in the same process and thread as the
 * Python loops, in turn with them. The constants come in as the Python side computes them
 * (law_consts, kinematic_consts), 32 doubles:
 *
 *   n T substeps dt X0 Y0 theta0 a b f_rear f_front
 *   gx gy gth gamma rho k1 k2 e1 e2 e3 a1 a2 p01 p02 xi01 xi02 scaling v_max omega_max
 */
#include <math.h>

#define NCOL 21

typedef struct {
  double gx, gy, gth, gamma, rho, k1, k2, e1, e2, e3, a1, a2, p01, p02, xi01, xi02;
  int scaling;
  double v_max, omega_max;
} LawConsts;

typedef struct {
  double xi1, xi2, tau, th_err, th_prev;
  int has_th;
  double rate, dtau, g10, g20, lgx, lgy, lgth;
} LawState;

typedef struct {
  double a, b, f_rear, f_front;
} PlantConsts;

typedef struct {
  double X, Y, theta, v_x, v_y, omega;
} PlantVec;

/* Python's float % (CPython float_rem): the result has the sign of the divisor. */
static double py_mod(double x, double y) {
  double m = fmod(x, y);
  if (m != 0.0) {
    if ((y < 0.0) != (m < 0.0)) m += y;
  } else {
    m = copysign(0.0, y);
  }
  return m;
}

static double py_max(double a, double b) { return b > a ? b : a; }

static const double TWO_PI = 2.0 * M_PI;

static double wrap(double angle) { return py_mod(angle + M_PI, TWO_PI) - M_PI; } /* angles.wrap */

/* -- the law (ssmr_control/law.py, transform.py, oscillator.py) ------------------------- */
static void rotate(double xi1, double xi2, double phase, double *o1, double *o2) {
  double c = cos(phase), s = sin(phase);
  *o1 = c * xi1 - s * xi2;
  *o2 = s * xi1 + c * xi2;
}

static void schedule(double tau, double psi0, double alpha, double eps, double *psi,
                     double *dpsi) {
  double e = psi0 * exp(-alpha * tau);
  *psi = e + eps;
  *dpsi = -alpha * e;
}

typedef struct {
  double v_x, omega, s, kappa, z1, z2, z3, psi1, psi2, xi1, xi2, u_omega, tau_s;
} Cmd;

static void law_compute(const LawConsts *c, LawState *st, double X, double Y, double theta,
                        Cmd *cmd) {
  double th_err;
  if (st->has_th)
    th_err = st->th_err + wrap(theta - st->th_prev);
  else
    th_err = wrap(theta - st->lgth);
  /* to_x (21)-(22) */
  double cth = cos(theta), sth = sin(theta);
  double ex = X - st->lgx, ey = Y - st->lgy;
  double x2 = cth * ex + sth * ey;
  double w = sth * ex - cth * ey;
  double x1 = th_err;
  double x3 = -th_err * x2 + 2.0 * w;
  double tau = st->tau;
  double psi1, dpsi1, psi2, dpsi2;
  schedule(tau, st->g10, c->a1, c->e1, &psi1, &dpsi1);
  schedule(tau, st->g20, c->a2, c->e2, &psi2, &dpsi2);
  double xi1 = st->xi1, xi2 = st->xi2;
  double xd1 = psi1 * xi1, xd2 = psi2 * xi2;
  double z1 = x1 - xd1, z2 = x2 - xd2;
  double z3 = x3 - xd1 * x2 + xd2 * x1;
  double k1 = c->k1, rho = c->rho;
  double gain = c->k2 + rho * rho / (rho * fabs(z3) + c->e3);
  double z3_act = z3; /* no dead band */
  double u_omega = (gain * z3_act + xi1 * xi2 * (psi2 * dpsi1 - psi1 * dpsi2) +
                    2.0 * k1 * (x2 * xd1 - x1 * xd2)) /
                   (psi1 * psi2 * (xi1 * xi1 + xi2 * xi2));
  double u1 = -k1 * z1 + dpsi1 * xi1 - u_omega * psi1 * xi2;
  double u2 = -k1 * z2 + dpsi2 * xi2 + u_omega * psi2 * xi1;
  double v_nom = u2 + u1 * w, w_nom = u1; /* to_robot */
  /* kappa_of */
  double s = fabs(v_nom * w_nom) / c->gamma;
  double kappa = 1.0;
  if (s > 1.0) {
    if (c->scaling == 0)
      kappa = 1.0 / s;
    else if (c->scaling == 1)
      kappa = 1.0 / sqrt(s);
  }
  if (c->v_max > 0.0 && fabs(v_nom) * kappa > c->v_max) kappa = c->v_max / fabs(v_nom);
  if (c->omega_max > 0.0 && fabs(w_nom) * kappa > c->omega_max)
    kappa = c->omega_max / fabs(w_nom);
  double v_x = kappa * v_nom, omega = kappa * w_nom;
  st->th_err = th_err;
  st->th_prev = theta;
  st->has_th = 1;
  st->rate = kappa * u_omega;
  st->dtau = kappa;
  cmd->v_x = v_x; cmd->omega = omega; cmd->s = s; cmd->kappa = kappa;
  cmd->z1 = z1; cmd->z2 = z2; cmd->z3 = z3; cmd->psi1 = psi1; cmd->psi2 = psi2;
  cmd->xi1 = xi1; cmd->xi2 = xi2; cmd->u_omega = u_omega; cmd->tau_s = tau;
}

static void law_advance(LawState *st, double T) {
  if (T <= 0.0) return;
  double a, b;
  rotate(st->xi1, st->xi2, st->rate * T, &a, &b);
  st->xi1 = a;
  st->xi2 = b;
  st->tau = st->tau + st->dtau * T;
}

/* -- the plant (ssmr_sim/plant.py, friction.py) ----------------------------------------- */
static void cs(double phi, double *C0, double *S0, double *C1, double *S1) {
  double a = fabs(phi), q = phi * phi;
  if (a < 0.01) {
    *C0 = 1.0 - q / 6.0 * (1.0 - q / 20.0 * (1.0 - q / 42.0));
    *S0 = phi * (0.5 - q / 24.0 * (1.0 - q / 30.0 * (1.0 - q / 56.0)));
    *C1 = 0.5 - q / 8.0 * (1.0 - q / 18.0 * (1.0 - q / 40.0));
    *S1 = phi * (1.0 / 3.0 - q / 30.0 * (1.0 - q / 28.0 * (1.0 - q / 54.0)));
    return;
  }
  if (a < 0.5) {
    double c0 = 0.0, s0 = 0.0, c1 = 0.0, s1 = 0.0, t = 1.0;
    for (int k = 0; k < 9; k++) {
      c0 += t / (double)(2 * k + 1);
      c1 += t / (double)(2 * k + 2);
      double t1 = t * phi / (double)(2 * k + 1);
      s0 += t1 / (double)(2 * k + 2);
      s1 += t1 / (double)(2 * k + 3);
      t = -t1 * phi / (double)(2 * k + 2);
    }
    *C0 = c0; *S0 = s0; *C1 = c1; *S1 = s1;
    return;
  }
  double s = sin(phi), c = cos(phi);
  *C0 = s / phi;
  *S0 = (1.0 - c) / phi;
  *C1 = (c + phi * s - 1.0) / q;
  *S1 = (s - phi * c) / q;
}

static void pose_delta(double theta, double v_x, double omega, double d, double v0, double acc,
                       double *dx, double *dy) {
  double C0, S0, C1, S1;
  cs(omega * d, &C0, &S0, &C1, &S1);
  double dd = d * d;
  double re = d * (v_x * C0 - v0 * S0) - acc * dd * S1;
  double im = d * (v_x * S0 + v0 * C0) + acc * dd * C1;
  double c = cos(theta), s = sin(theta);
  *dx = c * re - s * im;
  *dy = s * re + c * im;
}

/* coulomb_next: one piece (d, v0, acc) and the state for the next; returns `more`. */
static int coulomb_next(double *v, double *t_left, int *i, double drive, double p1, double f1,
                        double p2, double f2, double *d, double *v0, double *acc_out) {
  double vv = *v, tl = *t_left;
  if (*i >= 6 || tl <= 0.0) {
    *d = tl; *v0 = vv; *acc_out = 0.0; *i += 1;
    return 0;
  }
  double lo = 0.0, hi = 0.0, acc;
  int at;
  if (fabs(vv - p1) <= 1e-12 * py_max(1.0, fabs(p1))) {
    vv = p1;
    double base = p1 > p2 ? f2 : (p1 < p2 ? -f2 : 0.0);
    lo = base - f1 - (p1 == p2 ? f2 : 0.0);
    hi = base + f1 + (p1 == p2 ? f2 : 0.0);
    at = 1;
  } else if (fabs(vv - p2) <= 1e-12 * py_max(1.0, fabs(p2))) {
    vv = p2;
    double base = f1;
    lo = base - f2;
    hi = base + f2;
    at = 1;
  } else {
    at = 0;
  }
  if (at) {
    if (lo <= drive && drive <= hi) {
      *d = tl; *v0 = vv; *acc_out = 0.0; *v = vv; *t_left = 0.0; *i += 1;
      return 0;
    }
    acc = drive > hi ? drive - hi : drive - lo;
  } else {
    double force = (vv > p1 ? f1 : -f1) + (vv > p2 ? f2 : -f2);
    acc = drive - force;
  }
  if (acc == 0.0) {
    *d = tl; *v0 = vv; *acc_out = 0.0; *v = vv; *t_left = 0.0; *i += 1;
    return 0;
  }
  int found = 1;
  double target = 0.0;
  if (acc > 0.0) {
    if (p1 > vv) target = p1;
    else if (p2 > vv) target = p2;
    else found = 0;
  } else {
    if (p2 < vv) target = p2;
    else if (p1 < vv) target = p1;
    else found = 0;
  }
  if (found) {
    double t_hit = (target - vv) / acc;
    if (t_hit < tl) {
      *d = t_hit; *v0 = vv; *acc_out = acc; *v = target; *t_left = tl - t_hit; *i += 1;
      return 1;
    }
  }
  *d = tl; *v0 = vv; *acc_out = acc; *v = vv; *t_left = 0.0; *i += 1;
  return 0;
}

static void kinematic_step(const PlantConsts *pc, PlantVec *ps, double v_x, double omega,
                           double dt) {
  double dX = 0.0, dY = 0.0, theta = ps->theta;
  double drive = -v_x * omega;
  /* axle_breakpoints */
  double p1 = pc->a * omega, f1 = pc->f_rear, p2 = -pc->b * omega, f2 = pc->f_front;
  if (p1 > p2) {
    double tp = p1, tf = f1;
    p1 = p2; f1 = f2; p2 = tp; f2 = tf;
  }
  double v = ps->v_y, t_left = dt, d = 0.0, v0 = 0.0, acc = 0.0;
  int i = 0, more = 1;
  while (more) {
    more = coulomb_next(&v, &t_left, &i, drive, p1, f1, p2, f2, &d, &v0, &acc);
    double ex, ey;
    pose_delta(theta, v_x, omega, d, v0, acc, &ex, &ey);
    dX += ex;
    dY += ey;
    theta += omega * d;
  }
  ps->X = ps->X + dX;
  ps->Y = ps->Y + dY;
  ps->theta = theta;
  ps->v_y = v0 + acc * d;
  ps->v_x = v_x;
  ps->omega = omega;
}

/* -- the loop (closed_loop.run_law_py with a trivial driver) ---------------------------- */
static void run(const LawConsts *lc, const PlantConsts *pc, PlantVec ps, long n, double T,
                int substeps, double dt, double *rows) {
  LawState st = {lc->xi01, lc->xi02, 0.0, 0.0, 0.0, 0, 0.0, 1.0, lc->p01, lc->p02,
                 lc->gx, lc->gy, lc->gth};
  Cmd cmd;
  for (long k = 0; k <= n; k++) {
    double t = (double)k * T;
    law_compute(lc, &st, ps.X, ps.Y, ps.theta, &cmd);
    double *r = rows + NCOL * k;
    r[0] = t; r[1] = ps.X; r[2] = ps.Y; r[3] = ps.theta; r[4] = ps.v_x; r[5] = ps.v_y;
    r[6] = ps.omega; r[7] = cmd.v_x; r[8] = cmd.omega; r[9] = cmd.kappa; r[10] = cmd.s;
    r[11] = cmd.z1; r[12] = cmd.z2; r[13] = cmd.z3; r[14] = cmd.psi1; r[15] = cmd.psi2;
    r[16] = cmd.xi1; r[17] = cmd.xi2; r[18] = cmd.u_omega; r[19] = cmd.tau_s;
    r[20] = 0.0; /* mode: TRACKING, the paper's law has no other (no hold, no progress check) */
    if (k == n) break;
    law_advance(&st, T);
    for (int j = 0; j < substeps; j++) kinematic_step(pc, &ps, cmd.v_x, cmd.omega, dt);
  }
}

/* The entry point (ctypes): ``args`` the 32 numbers of the module comment, as doubles; ``rows``
 * (n + 1) x 20, filled. Returns 0, or 2 for a bad argument. */
int paper_loop(const double *args, double *rows) {
  int ai = 0;
  long n = (long)args[ai++];
  double T = args[ai++];
  int substeps = (int)args[ai++];
  double dt = args[ai++];
  PlantVec ps = {0};
  ps.X = args[ai++];
  ps.Y = args[ai++];
  ps.theta = args[ai++];
  PlantConsts pc;
  pc.a = args[ai++];
  pc.b = args[ai++];
  pc.f_rear = args[ai++];
  pc.f_front = args[ai++];
  LawConsts lc;
  double *f[] = {&lc.gx, &lc.gy, &lc.gth, &lc.gamma, &lc.rho, &lc.k1, &lc.k2, &lc.e1, &lc.e2,
                 &lc.e3, &lc.a1, &lc.a2, &lc.p01, &lc.p02, &lc.xi01, &lc.xi02};
  for (int j = 0; j < 16; j++) *f[j] = args[ai++];
  lc.scaling = (int)args[ai++];
  lc.v_max = args[ai++];
  lc.omega_max = args[ai++];
  if (n < 0 || substeps < 1) return 2;
  run(&lc, &pc, ps, n, T, substeps, dt, rows);
  return 0;
}
