/*
 * A hand-written, fused C loop of one step of the 2-D discrete model (8.1)-(8.2), paper form,
 * on the 16-direction stencil, with the check the adaptive stepper makes on every step
 * (Properties 5.1-5.4, the slope bound along all 16 directions).
 *
 * It is the yardstick of the 16-direction kernels (benchmarks/reference16.py), as step2d.c is
 * of the 4-direction ones. It is not part of the package.
 *
 * Layout: fields are C-ordered (n+1) x (n+1) arrays, a[k*(n+1) + i]; rows k, columns i. The
 * edge rows and columns (k or i = 0 or n) are sinks: u stays, v = 0, and what reaches them is
 * the outflow. Every interior node is active; there are no walls.
 *
 * Directions d (row offset dk, column offset di), numbered as grainflow's stencil of 16:
 *   0 (0,1)  1 (1,0)  2 (1,1)  3 (1,-1)  4 (1,2)  5 (2,1)  6 (2,-1)  7 (1,-2), and d + 8 the
 *   opposite of d. Lengths h = 1, sqrt(2), sqrt(5) (in units of dx). The eight axes and
 *   diagonals (0-3, 8-11) are the carriers of rolling matter; the knight's moves (4-7, 12-15)
 *   only bound the slopes. A diagonal or knight's move is open when both nodes its segment
 *   passes between are active (and its target lies in the array); on this table that closes
 *   some directions of the nodes within two of the edge, and every diagonal into a sink. Those
 *   nodes take a bit mask of their open directions (bit d; bit d + 16 when it leads to a sink),
 *   the rest of the interior the constant "all open" mask, so that one inlined body serves both.
 *
 * One step, g_d = (u - u_d)/h_d the reduced drop toward direction d, eps = 1e-9*alpha*dx:
 *  (8.1) deposit: s = the largest g_d over the 16 directions; if s > eps,
 *        du = gamma*dt*(alpha - min(s/dx, alpha))*v, else (flat or cavity)
 *        du = min(v, max(0, min_d(u_d + alpha*h_d*dx) - u)), the conversion capped at the
 *        critical angle; u_new = u + du, v* = max(v - (u_new - u), 0).
 *  splitting coefficients of the NEW standing layer over the 8 carriers: none if no g_d > eps;
 *        with one or two steepest carriers (ties within eps), the PAIR split between the
 *        steepest one and the steeper carrier beside it (45 degrees apart, cosine c):
 *        r1 = (g1 - c*g2)/(1 - c^2)/g1, r2 = (g2 - c*g1)/(1 - c^2)/g2, when g2 > c*g1 (and g2
 *        is tied with g1 if two are steepest); otherwise 1/m to each of the m steepest.
 *  (8.2) transport, upwind from the higher carriers of the new standing layer:
 *        v_new = v* + dt*beta/dx^2 * sum_{higher nb} r_{nb->me} (g/h)(v*_nb - v*) + dt*f,
 *        g = (u_nb - u)/h; v_new = dt*f at a peak (no higher, some lower carrier), v* + dt*f on
 *        a flat. A node beside a sink sends it (sum of its shares toward sinks) times what it
 *        loses: dt*beta/dx^2 * sum_{higher nb} r_{nb->me} g/h * v* (v* at a peak); the sum of
 *        those, times dx^2, is the outflow.
 *  check: finite; tiny negatives of v (> -tol) set to 0; u, v >= 0; u_new >= u; u + v below
 *        max_bound; |u_new - u_new_d| <= alpha*(1 + 1e-9)*h_d*dx + tol along every open
 *        direction (a pair of active nodes checked from its first end, a pair with a sink from
 *        the active one); and the maxima of |du|, |dv|, u + v and v over the whole table.
 * The formulas and their order of operations are those of grainflow's generated kernels
 * (grainflow.kernels.stencil_templates: deposit, shares, step_paper and check_stencil), so
 * that the two agree to the last bit; the outflow is summed row by row in row order as there.
 *
 * Fusion: each thread owns a band of rows and streams through it once. At row k, the deposit
 * of row k+2 (which reads u two rows away, knight's moves, straight from the input) and the
 * splitting coefficients of row k+1 go into small ring buffers of rows that stay in cache:
 * u_new and v* of rows k-2..k+2 (the check reaches two rows away) and the eight coefficients
 * of rows k-1..k+1 (the carriers reach one). Then row k is transported and checked, so u and v
 * are read once and u_new, v_new written once per step. The rows of halo at each end of a band
 * (two of deposit, one of coefficients) are recomputed by its thread: no synchronisation inside
 * a step. Within a row, the deposit of the nodes with all 16 directions open is one loop
 * without branches, which the compiler vectorises; the rare flat nodes (no drop above eps) are
 * redone after it. Built with -fopenmp the bands run in parallel; without it, the pragmas are
 * ignored.
 * Build without contraction of a*b + c into fused multiply-adds (-ffp-contract=off) to keep
 * the round-off of the compiled kernels.
 */
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#ifdef _OPENMP
#include <omp.h>
#endif

/* max and min as compare-and-select (fmax/fmin are library calls under strict IEEE rules) */
#define MAX(a, b) ((a) > (b) ? (a) : (b))
#define MIN(a, b) ((a) < (b) ? (a) : (b))
#define INLINE static inline __attribute__((always_inline))

#define DEP_RING 5   /* u_new and v* rows k-2 .. k+2 */
#define SHR_RING 3   /* splitting-coefficient rows k-1 .. k+1 */
#define CARRIERS 8   /* coefficient slots: directions 0 1 2 3 8 9 10 11 */
#define ALL_OPEN 0xFFFFu
#define SINK_SHIFT 16

/* 1/h and h of the three lengths, and the pair split, as grainflow writes them */
#define INV_H2 0.7071067811865475
#define INV_H5 0.4472135954999579
#define H2 1.4142135623730951
#define H5 2.23606797749979
#define PAIR_COS 0.7071067811865476
#define PAIR_INV_S2 2.0000000000000004
#define TIE_RTOL 1e-9

enum { OK = 0, NONFINITE = 1, NEGATIVE = 2, U_DECREASED = 3, SLOPE = 4, MAX_HEIGHT = 5 };
enum { ENF_NONNEG = 1, ENF_MONOTONE = 2, ENF_SLOPE = 4, ENF_MAX = 8 };

/* Doubles of work space each thread needs: rings of u_new and v*, the eight coefficients,
   a row of scratch and the outflow of each row. */
size_t step2d16_work_per_thread(int n) {
    return (size_t)(n + 1) * (2 * DEP_RING + CARRIERS * SHR_RING + 2);
}

typedef struct {
    int code;          /* first failing property (not NONFINITE) */
    long where;
    double value;
    long nonfinite;    /* first non-finite node, or -1 */
    double nf_value;
    double du_max, dv_max, top, vmax;
} result_t;

/* Open directions of interior node (k, i): bit d, and bit d + 16 when it leads to a sink. */
static unsigned open_mask(int n, int k, int i) {
    static const int dk[16] = {0, 1, 1, 1, 1, 2, 2, 1, 0, -1, -1, -1, -1, -2, -2, -1};
    static const int di[16] = {1, 0, 1, -1, 2, 1, -1, -2, -1, 0, -1, 1, -2, -1, 1, 2};
    unsigned bits = 0;
#define INSIDE(x) ((x) >= 1 && (x) <= n - 1)
    for (int d = 0; d < 16; d++) {
        const int a = dk[d], b = di[d];
        int ok;
        if (a == 0 || b == 0) ok = 1;                              /* axis */
        else if (abs(a) == 1 && abs(b) == 1) ok = INSIDE(k + a) && INSIDE(i + b);
        else if (abs(b) == 2) ok = INSIDE(k + a) && INSIDE(i + b / 2);
        else ok = INSIDE(k + a / 2) && INSIDE(i + b);
        if (ok) {
            bits |= 1u << d;
            if (!(INSIDE(k + a) && INSIDE(i + b))) bits |= 1u << (d + SINK_SHIFT);
        }
    }
#undef INSIDE
    return bits;
}

/* (8.1) at node p = u + k*M + i (M = n+1) with open directions m. */
INLINE void deposit_node(unsigned m, const double *p, ptrdiff_t M, double vi, double dt,
                         double dx, double alpha, double gamma, double eps,
                         double *un, double *vs) {
    const double c = p[0];
    const double g0 = (m & 0x1u) ? (c - p[1]) * 1.0 : -INFINITY;
    const double g1 = (m & 0x2u) ? (c - p[M]) * 1.0 : -INFINITY;
    const double g2 = (m & 0x4u) ? (c - p[M + 1]) * INV_H2 : -INFINITY;
    const double g3 = (m & 0x8u) ? (c - p[M - 1]) * INV_H2 : -INFINITY;
    const double g4 = (m & 0x10u) ? (c - p[M + 2]) * INV_H5 : -INFINITY;
    const double g5 = (m & 0x20u) ? (c - p[2 * M + 1]) * INV_H5 : -INFINITY;
    const double g6 = (m & 0x40u) ? (c - p[2 * M - 1]) * INV_H5 : -INFINITY;
    const double g7 = (m & 0x80u) ? (c - p[M - 2]) * INV_H5 : -INFINITY;
    const double g8 = (m & 0x100u) ? (c - p[-1]) * 1.0 : -INFINITY;
    const double g9 = (m & 0x200u) ? (c - p[-M]) * 1.0 : -INFINITY;
    const double g10 = (m & 0x400u) ? (c - p[-M - 1]) * INV_H2 : -INFINITY;
    const double g11 = (m & 0x800u) ? (c - p[-M + 1]) * INV_H2 : -INFINITY;
    const double g12 = (m & 0x1000u) ? (c - p[-M - 2]) * INV_H5 : -INFINITY;
    const double g13 = (m & 0x2000u) ? (c - p[-2 * M - 1]) * INV_H5 : -INFINITY;
    const double g14 = (m & 0x4000u) ? (c - p[-2 * M + 1]) * INV_H5 : -INFINITY;
    const double g15 = (m & 0x8000u) ? (c - p[-M + 2]) * INV_H5 : -INFINITY;
    const double top = MAX(MAX(MAX(MAX(g0, g1), MAX(g2, g3)), MAX(MAX(g4, g5), MAX(g6, g7))),
                           MAX(MAX(MAX(g8, g9), MAX(g10, g11)), MAX(MAX(g12, g13), MAX(g14, g15))));
    double du;
    if (top > eps) {
        const double slope = MIN(top / dx, alpha);
        du = gamma * dt * (alpha - slope) * vi;
    } else { /* the lowest ceiling min_d (u_d + alpha*h_d*dx) */
        double ceiling = INFINITY;
        if (m & 0x1u) ceiling = MIN(ceiling, p[1] + alpha * 1.0 * dx);
        if (m & 0x2u) ceiling = MIN(ceiling, p[M] + alpha * 1.0 * dx);
        if (m & 0x4u) ceiling = MIN(ceiling, p[M + 1] + alpha * H2 * dx);
        if (m & 0x8u) ceiling = MIN(ceiling, p[M - 1] + alpha * H2 * dx);
        if (m & 0x10u) ceiling = MIN(ceiling, p[M + 2] + alpha * H5 * dx);
        if (m & 0x20u) ceiling = MIN(ceiling, p[2 * M + 1] + alpha * H5 * dx);
        if (m & 0x40u) ceiling = MIN(ceiling, p[2 * M - 1] + alpha * H5 * dx);
        if (m & 0x80u) ceiling = MIN(ceiling, p[M - 2] + alpha * H5 * dx);
        if (m & 0x100u) ceiling = MIN(ceiling, p[-1] + alpha * 1.0 * dx);
        if (m & 0x200u) ceiling = MIN(ceiling, p[-M] + alpha * 1.0 * dx);
        if (m & 0x400u) ceiling = MIN(ceiling, p[-M - 1] + alpha * H2 * dx);
        if (m & 0x800u) ceiling = MIN(ceiling, p[-M + 1] + alpha * H2 * dx);
        if (m & 0x1000u) ceiling = MIN(ceiling, p[-M - 2] + alpha * H5 * dx);
        if (m & 0x2000u) ceiling = MIN(ceiling, p[-2 * M - 1] + alpha * H5 * dx);
        if (m & 0x4000u) ceiling = MIN(ceiling, p[-2 * M + 1] + alpha * H5 * dx);
        if (m & 0x8000u) ceiling = MIN(ceiling, p[-M + 2] + alpha * H5 * dx);
        du = MIN(vi, MAX(ceiling - c, 0.0));
    }
    const double u1 = c + du;
    *un = u1;
    *vs = MAX(vi - (u1 - c), 0.0); /* no -ulp(u) left by round-off */
}

/* (8.1) over the all-open run [lo, hi] of row r (p = u + r*M): the sloped form everywhere, in
   a loop the compiler vectorises, then the flat form (top <= eps, rare) node by node. */
static void deposit_run(int lo, int hi, const double *restrict ur, ptrdiff_t M,
                        const double *restrict vr, double dt, double dx, double alpha,
                        double gamma, double eps, double *restrict un, double *restrict vs,
                        double *restrict tp) {
    for (int i = lo; i <= hi; i++) {
        const double *p = ur + i;
        const double c = p[0];
        const double g0 = (c - p[1]) * 1.0, g1 = (c - p[M]) * 1.0;
        const double g2 = (c - p[M + 1]) * INV_H2, g3 = (c - p[M - 1]) * INV_H2;
        const double g4 = (c - p[M + 2]) * INV_H5, g5 = (c - p[2 * M + 1]) * INV_H5;
        const double g6 = (c - p[2 * M - 1]) * INV_H5, g7 = (c - p[M - 2]) * INV_H5;
        const double g8 = (c - p[-1]) * 1.0, g9 = (c - p[-M]) * 1.0;
        const double g10 = (c - p[-M - 1]) * INV_H2, g11 = (c - p[-M + 1]) * INV_H2;
        const double g12 = (c - p[-M - 2]) * INV_H5, g13 = (c - p[-2 * M - 1]) * INV_H5;
        const double g14 = (c - p[-2 * M + 1]) * INV_H5, g15 = (c - p[-M + 2]) * INV_H5;
        const double top = MAX(MAX(MAX(MAX(g0, g1), MAX(g2, g3)), MAX(MAX(g4, g5), MAX(g6, g7))),
                               MAX(MAX(MAX(g8, g9), MAX(g10, g11)), MAX(MAX(g12, g13), MAX(g14, g15))));
        const double vi = vr[i];
        const double slope = MIN(top / dx, alpha);
        const double du = gamma * dt * (alpha - slope) * vi;
        const double u1 = c + du;
        tp[i] = top;
        un[i] = u1;
        vs[i] = MAX(vi - (u1 - c), 0.0);
    }
    for (int i = lo; i <= hi; i++)
        if (!(tp[i] > eps))
            deposit_node(ALL_OPEN, ur + i, M, vr[i], dt, dx, alpha, gamma, eps, un + i, vs + i);
}

/* (8.1) for row r into the rings (tp: a row of scratch). */
static void deposit_row(int n, int r, const double *u, const double *v, double dt, double dx,
                        double alpha, double gamma, double eps, double *un, double *vs,
                        double *tp) {
    const ptrdiff_t M = n + 1;
    const double *ur = u + (size_t)r * M, *vr = v + (size_t)r * M;
    if (r == 0 || r == n) {
        for (int i = 0; i <= n; i++) { un[i] = ur[i]; vs[i] = 0.0; }
        return;
    }
    un[0] = ur[0]; vs[0] = 0.0; un[n] = ur[n]; vs[n] = 0.0;
    const int deep = r >= 3 && r <= n - 3;
    const int lo = deep ? 3 : n, hi = deep ? n - 3 : 0; /* the all-open run of the row */
    for (int i = 1; i < n && i < lo; i++)
        deposit_node(open_mask(n, r, i), ur + i, M, vr[i], dt, dx, alpha, gamma, eps, un + i, vs + i);
    if (deep) deposit_run(lo, hi, ur, M, vr, dt, dx, alpha, gamma, eps, un, vs, tp);
    for (int i = (hi + 1 > lo ? hi + 1 : lo); i < n; i++)
        deposit_node(open_mask(n, r, i), ur + i, M, vr[i], dt, dx, alpha, gamma, eps, un + i, vs + i);
}

/* Splitting coefficients of node i of a row of the new standing layer (rows d, c, up below,
   at, above it); s[j] the share toward carrier j (slots of directions 0 1 2 3 8 9 10 11). */
INLINE void shares_node(unsigned m, const double *dn, const double *cn, const double *up,
                        int i, double eps, double *const *s) {
    const double c = cn[i];
    double g[CARRIERS];
    g[0] = (m & 0x1u) ? (c - cn[i + 1]) * 1.0 : -INFINITY;
    g[1] = (m & 0x2u) ? (c - up[i]) * 1.0 : -INFINITY;
    g[2] = (m & 0x4u) ? (c - up[i + 1]) * INV_H2 : -INFINITY;
    g[3] = (m & 0x8u) ? (c - up[i - 1]) * INV_H2 : -INFINITY;
    g[4] = (m & 0x100u) ? (c - cn[i - 1]) * 1.0 : -INFINITY;
    g[5] = (m & 0x200u) ? (c - dn[i]) * 1.0 : -INFINITY;
    g[6] = (m & 0x400u) ? (c - dn[i - 1]) * INV_H2 : -INFINITY;
    g[7] = (m & 0x800u) ? (c - dn[i + 1]) * INV_H2 : -INFINITY;
    for (int j = 0; j < CARRIERS; j++) s[j][i] = 0.0;
    const double top = MAX(MAX(MAX(g[0], g[1]), MAX(g[2], g[3])),
                           MAX(MAX(g[4], g[5]), MAX(g[6], g[7])));
    if (top <= eps) return;
    const double cut = top - eps;
    int steep = 0, tied[CARRIERS];
    for (int j = 0; j < CARRIERS; j++) { tied[j] = g[j] > eps && g[j] >= cut; steep += tied[j]; }
    if (steep <= 2) { /* the steepest carrier, and the steeper one beside it */
        /* the carriers beside each by angle (slots): counter-clockwise next, and prev */
        static const int next[CARRIERS] = {2, 3, 1, 4, 6, 7, 5, 0};
        static const int prev[CARRIERS] = {7, 2, 0, 1, 3, 6, 4, 5};
        int b1 = 0;
        while (!tied[b1]) b1++;
        const double top1 = g[b1];
        const int b2 = g[next[b1]] >= g[prev[b1]] ? next[b1] : prev[b1];
        const double top2 = g[b2];
        if (top2 > eps && top2 > top1 * PAIR_COS && (steep == 1 || top2 >= cut)) {
            s[b1][i] = (top1 - top2 * PAIR_COS) * PAIR_INV_S2 / top1;
            s[b2][i] = (top2 - top1 * PAIR_COS) * PAIR_INV_S2 / top2;
            return;
        }
    }
    const double w = 1.0 / (double)steep;
    for (int j = 0; j < CARRIERS; j++) if (tied[j]) s[j][i] = w;
}

/* Splitting coefficients of row r (rows r-1, r, r+1 of u_new in the ring). */
static void shares_row(int n, int r, const double *dn, const double *cn, const double *up,
                       double eps, double *const *s) {
    if (r == 0 || r == n) {
        for (int j = 0; j < CARRIERS; j++) for (int i = 0; i <= n; i++) s[j][i] = 0.0;
        return;
    }
    for (int j = 0; j < CARRIERS; j++) { s[j][0] = 0.0; s[j][n] = 0.0; }
    const int deep = r >= 2 && r <= n - 2; /* all carriers open in columns 2 .. n-2 */
    const int lo = deep ? 2 : n, hi = deep ? n - 2 : 0;
    for (int i = 1; i < n && i < lo; i++) shares_node(open_mask(n, r, i), dn, cn, up, i, eps, s);
    for (int i = lo; i <= hi; i++) shares_node(ALL_OPEN, dn, cn, up, i, eps, s);
    for (int i = (hi + 1 > lo ? hi + 1 : lo); i < n; i++)
        shares_node(open_mask(n, r, i), dn, cn, up, i, eps, s);
}

/* The rows of u_new a node of row k sees, k-2 .. k+2, and of v* and the coefficients. */
typedef struct {
    const double *un[5];        /* un[2 + dk] */
    const double *vs[3];        /* vs[1 + dk] */
    const double *const *sh[3]; /* sh[1 + dk][slot] */
} rows_t;

/* The first property node i of row k breaks, as grainflow's check names it: (code, value). */
INLINE int node_check(unsigned m, const rows_t *R, int i, double un, double vn, double uo,
                      double dx, double slope_bound, double max_bound, double tol, int enforce,
                      double *value) {
    if ((enforce & ENF_NONNEG) && (un < -tol || vn < -tol)) { *value = MIN(un, vn); return NEGATIVE; }
    if ((enforce & ENF_MONOTONE) && un < uo - tol) { *value = un - uo; return U_DECREASED; }
    if ((enforce & ENF_MAX) && un + vn > max_bound + tol) { *value = un + vn; return MAX_HEIGHT; }
    if (enforce & ENF_SLOPE) {
        const double *const *U = R->un;
#define SLOPE_TEST(bit, row, di, h)                                                          \
        if (m & (bit)) {                                                                     \
            const double diff = fabs(un - U[2 + (row)][i + (di)]);                           \
            if (diff > slope_bound * (h) + tol) { *value = diff / ((h) * dx); return SLOPE; } \
        }
        SLOPE_TEST(0x1u, 0, 1, 1.0)
        SLOPE_TEST(0x2u, 1, 0, 1.0)
        SLOPE_TEST(0x4u, 1, 1, H2)
        SLOPE_TEST(0x8u, 1, -1, H2)
        SLOPE_TEST(0x10u, 1, 2, H5)
        SLOPE_TEST(0x20u, 2, 1, H5)
        SLOPE_TEST(0x40u, 2, -1, H5)
        SLOPE_TEST(0x80u, 1, -2, H5)
        SLOPE_TEST(0x1000000u, 0, -1, 1.0)
        SLOPE_TEST(0x2000000u, -1, 0, 1.0)
        SLOPE_TEST(0x4000000u, -1, -1, H2)
        SLOPE_TEST(0x8000000u, -1, 1, H2)
        SLOPE_TEST(0x10000000u, -1, -2, H5)
        SLOPE_TEST(0x20000000u, -2, -1, H5)
        SLOPE_TEST(0x40000000u, -2, 1, H5)
        SLOPE_TEST(0x80000000u, -1, 2, H5)
#undef SLOPE_TEST
    }
    return OK;
}

/* Whether node i of row k breaks a property (the same tests as node_check, as one flag). */
INLINE int node_bad(unsigned m, const rows_t *R, int i, double un, double vn, double uo,
                    double sb1, double sb2, double sb5, double max_bound, double tol,
                    int enforce) {
    int bad = ((enforce & ENF_NONNEG) && (un < -tol || vn < -tol))
            | ((enforce & ENF_MONOTONE) && un < uo - tol)
            | ((enforce & ENF_MAX) && un + vn > max_bound + tol);
    if (enforce & ENF_SLOPE) {
        const double *const *U = R->un;
#define STEEP(bit, row, di, sb) ((m & (bit)) && fabs(un - U[2 + (row)][i + (di)]) > (sb))
        bad |= STEEP(0x1u, 0, 1, sb1) | STEEP(0x2u, 1, 0, sb1) | STEEP(0x4u, 1, 1, sb2)
             | STEEP(0x8u, 1, -1, sb2) | STEEP(0x10u, 1, 2, sb5) | STEEP(0x20u, 2, 1, sb5)
             | STEEP(0x40u, 2, -1, sb5) | STEEP(0x80u, 1, -2, sb5);
        if (m >> SINK_SHIFT)
            bad |= STEEP(0x1000000u, 0, -1, sb1) | STEEP(0x2000000u, -1, 0, sb1)
                 | STEEP(0x4000000u, -1, -1, sb2) | STEEP(0x8000000u, -1, 1, sb2)
                 | STEEP(0x10000000u, -1, -2, sb5) | STEEP(0x20000000u, -2, -1, sb5)
                 | STEEP(0x40000000u, -2, 1, sb5) | STEEP(0x80000000u, -1, 2, sb5);
#undef STEEP
    }
    return bad;
}

/* The per-row sums of the check. */
typedef struct {
    double du_max, dv_max, top, vmax, outflow;
    int nonfinite, bad;
} row_acc_t;

/* (8.2) and the check at node i of row k. */
INLINE void transport_node(unsigned m, const rows_t *R, int i, const double *fk,
                           const double *uo, const double *vo, double *uw, double *vw,
                           double dt, double eps, double c, double tol, double sb1, double sb2,
                           double sb5, double max_bound, int enforce, row_acc_t *acc) {
    const double *const *U = R->un;
    const double *const *V = R->vs;
    const double *const *const *S = R->sh;
    const double uc = U[2][i], vc = V[1][i];
    int higher = 0, lower = 0;
    double flux = 0.0, speed = 0.0;
    /* carrier d toward (dk, di): the neighbour's share toward me is its slot of d's opposite */
#define INFLOW(bit, dk, di, invh, back)                                                      \
    if (m & (bit)) {                                                                         \
        const double g = (U[2 + (dk)][i + (di)] - uc) * (invh);                              \
        if (g > eps) {                                                                       \
            higher = 1;                                                                      \
            double r_in = S[1 + (dk)][back][i + (di)];                                       \
            r_in *= g * (invh);                                                              \
            flux += r_in * (V[1 + (dk)][i + (di)] - vc);                                     \
            speed += r_in;                                                                   \
        } else if (g < -eps) {                                                               \
            lower = 1;                                                                       \
        }                                                                                    \
    }
    INFLOW(0x1u, 0, 1, 1.0, 4)
    INFLOW(0x2u, 1, 0, 1.0, 5)
    INFLOW(0x4u, 1, 1, INV_H2, 6)
    INFLOW(0x8u, 1, -1, INV_H2, 7)
    INFLOW(0x100u, 0, -1, 1.0, 0)
    INFLOW(0x200u, -1, 0, 1.0, 1)
    INFLOW(0x400u, -1, -1, INV_H2, 2)
    INFLOW(0x800u, -1, 1, INV_H2, 3)
#undef INFLOW
    double res, loss;
    if (!higher) {
        res = lower ? 0.0 : vc;
        loss = vc - res;
    } else {
        res = vc + c * flux;
        loss = c * speed * vc;
    }
    double vn = res + dt * fk[i];
    if (m >> SINK_SHIFT) { /* a neighbour is a sink: it receives my shares toward it */
        double r = 0.0;
        if (m & 0x10000u) r += S[1][0][i];
        if (m & 0x20000u) r += S[1][1][i];
        if (m & 0x40000u) r += S[1][2][i];
        if (m & 0x80000u) r += S[1][3][i];
        if (m & 0x1000000u) r += S[1][4][i];
        if (m & 0x2000000u) r += S[1][5][i];
        if (m & 0x4000000u) r += S[1][6][i];
        if (m & 0x8000000u) r += S[1][7][i];
        acc->outflow += r * loss;
    }
    /* the stepper's check (check_stencil) */
    const double un = uc;
    if (!(isfinite(un) && isfinite(vn))) {
        acc->nonfinite = 1;
        uw[i] = un;
        vw[i] = vn;
        return;
    }
    if (vn < 0.0 && vn >= -tol) vn = 0.0;
    uw[i] = un;
    vw[i] = vn;
    acc->du_max = MAX(acc->du_max, fabs(un - uo[i]));
    acc->dv_max = MAX(acc->dv_max, fabs(vn - vo[i]));
    acc->top = MAX(acc->top, un + vn);
    acc->vmax = MAX(acc->vmax, vn);
    acc->bad |= node_bad(m, R, i, un, vn, uo[i], sb1, sb2, sb5, max_bound, tol, enforce);
}

/* A sink node of the output: u unchanged, v = 0, into the maxima of the check. */
INLINE void sink_node(double uo, double vo, double *uw, double *vw, row_acc_t *acc) {
    *uw = uo;
    *vw = 0.0;
    if (!isfinite(uo)) { acc->nonfinite = 1; return; }
    acc->dv_max = MAX(acc->dv_max, fabs(0.0 - vo));
    acc->top = MAX(acc->top, uo + 0.0);
}

/* The first non-finite node of row k (flat index) and its non-finite value. */
static void first_nonfinite(int n, int k, const double *uw, const double *vw, result_t *res) {
    const long base = (long)k * (n + 1);
    for (int i = 0; i <= n; i++)
        if (!(isfinite(uw[i]) && isfinite(vw[i]))) {
            if (res->nonfinite < 0 || base + i < res->nonfinite) {
                res->nonfinite = base + i;
                res->nf_value = isfinite(uw[i]) ? vw[i] : uw[i];
            }
            return;
        }
}

/* The slow path, run only for a row that failed a check: its first failing node and why. */
static void locate(int n, int k, const rows_t *R, const double *uo, const double *uw,
                   const double *vw, double dx, double slope_bound, double max_bound,
                   double tol, int enforce, result_t *res) {
    if (res->code != OK) return; /* an earlier row of the band failed */
    const long base = (long)k * (n + 1);
    for (int i = 1; i < n; i++) {
        if (!(isfinite(uw[i]) && isfinite(vw[i]))) continue;
        double value = 0.0;
        int code = node_check(open_mask(n, k, i), R, i, uw[i], vw[i], uo[i], dx, slope_bound,
                              max_bound, tol, enforce, &value);
        if (code != OK) { res->code = code; res->where = base + i; res->value = value; return; }
    }
}

INLINE void merge_row(const row_acc_t *acc, result_t *res) {
    res->du_max = MAX(res->du_max, acc->du_max);
    res->dv_max = MAX(res->dv_max, acc->dv_max);
    res->top = MAX(res->top, acc->top);
    res->vmax = MAX(res->vmax, acc->vmax);
}

/* One band of rows [k0, k1) of the interior, fused; row_out[k] the outflow of row k. */
static void band(int n, int k0, int k1, const double *u, const double *v, const double *f,
                 double dt, double dx, double alpha, double beta, double gamma,
                 double max_bound, double tol, int enforce, double *u_new, double *v_new,
                 double *work, double *row_out, result_t *res) {
    const ptrdiff_t M = n + 1;
    const double eps = TIE_RTOL * alpha * dx;
    const double c = dt * beta / (dx * dx);
    const double slope_bound = alpha * (1.0 + TIE_RTOL) * dx;
    const double sb1 = slope_bound * 1.0 + tol, sb2 = slope_bound * H2 + tol;
    const double sb5 = slope_bound * H5 + tol;
    double *un_ring = work, *vs_ring = work + (size_t)DEP_RING * M;
    double *sh_ring = work + (size_t)2 * DEP_RING * M;
    double *tp = sh_ring + (size_t)CARRIERS * SHR_RING * M;
#define UN(r) (un_ring + (size_t)(((r) + DEP_RING) % DEP_RING) * M)
#define VS(r) (vs_ring + (size_t)(((r) + DEP_RING) % DEP_RING) * M)
#define SH(r, j) (sh_ring + ((size_t)(((r) + SHR_RING) % SHR_RING) * CARRIERS + (j)) * M)
    double *sh[SHR_RING][CARRIERS];
    for (int r = 0; r < SHR_RING; r++)
        for (int j = 0; j < CARRIERS; j++) sh[r][j] = SH(r, j);
#define SHROW(r) (sh[((r) + SHR_RING) % SHR_RING])

    for (int r = k0 - 2; r <= k0 + 1; r++)
        if (r >= 0 && r <= n) deposit_row(n, r, u, v, dt, dx, alpha, gamma, eps, UN(r), VS(r), tp);
    for (int r = k0 - 1; r <= k0; r++)
        if (r >= 0 && r <= n)
            shares_row(n, r, r > 0 ? UN(r - 1) : NULL, UN(r), r < n ? UN(r + 1) : NULL, eps,
                       SHROW(r));

    for (int k = k0; k < k1; k++) {
        if (k + 2 <= n) deposit_row(n, k + 2, u, v, dt, dx, alpha, gamma, eps, UN(k + 2), VS(k + 2),
                                    tp);
        shares_row(n, k + 1, UN(k), UN(k + 1), k + 1 < n ? UN(k + 2) : NULL, eps, SHROW(k + 1));
        rows_t R;
        for (int d = -2; d <= 2; d++) R.un[2 + d] = UN(k + d);
        for (int d = -1; d <= 1; d++) {
            R.vs[1 + d] = VS(k + d);
            R.sh[1 + d] = (const double *const *)SHROW(k + d);
        }
        const double *uo = u + (size_t)k * M, *vo = v + (size_t)k * M, *fk = f + (size_t)k * M;
        double *uw = u_new + (size_t)k * M, *vw = v_new + (size_t)k * M;
        /* row accumulators in locals: the compiler need not store them through res */
        row_acc_t acc = {0.0, 0.0, 0.0, 0.0, 0.0, 0, 0};
        sink_node(uo[0], vo[0], uw, vw, &acc);
        const int deep = k >= 3 && k <= n - 3;
        const int lo = deep ? 3 : n, hi = deep ? n - 3 : 0;
        for (int i = 1; i < n && i < lo; i++)
            transport_node(open_mask(n, k, i), &R, i, fk, uo, vo, uw, vw, dt, eps, c, tol,
                           sb1, sb2, sb5, max_bound, enforce, &acc);
        for (int i = lo; i <= hi; i++)
            transport_node(ALL_OPEN, &R, i, fk, uo, vo, uw, vw, dt, eps, c, tol,
                           sb1, sb2, sb5, max_bound, enforce, &acc);
        for (int i = (hi + 1 > lo ? hi + 1 : lo); i < n; i++)
            transport_node(open_mask(n, k, i), &R, i, fk, uo, vo, uw, vw, dt, eps, c, tol,
                           sb1, sb2, sb5, max_bound, enforce, &acc);
        sink_node(uo[n], vo[n], uw + n, vw + n, &acc);
        if (acc.nonfinite) first_nonfinite(n, k, uw, vw, res);
        if (acc.bad) locate(n, k, &R, uo, uw, vw, dx, slope_bound, max_bound, tol, enforce, res);
        row_out[k] = acc.outflow;
        merge_row(&acc, res);
    }
#undef UN
#undef VS
#undef SH
#undef SHROW
}

/* An edge row (k = 0 or n): sinks only. */
static void edge_row(int n, int k, const double *u, const double *v, double *u_new,
                     double *v_new, result_t *res) {
    const size_t base = (size_t)k * (n + 1);
    row_acc_t acc = {0.0, 0.0, 0.0, 0.0, 0.0, 0, 0};
    for (int i = 0; i <= n; i++)
        sink_node(u[base + i], v[base + i], u_new + base + i, v_new + base + i, &acc);
    if (acc.nonfinite) first_nonfinite(n, k, u_new + base, v_new + base, res);
    merge_row(&acc, res);
}

/*
 * One step. Returns the check's code (0: valid) and fills info with
 * [node (flat index), value, max |du|, max |dv|, max(u+v), max v, outflow (mass)].
 * A non-finite node wins over every other failure (and is not in the maxima), as in the check.
 * work holds nthreads * step2d16_work_per_thread(n) doubles.
 */
int step2d16(int n, const double *u, const double *v, const double *f, double dt, double dx,
             double alpha, double beta, double gamma, double max_bound, double tol, int enforce,
             double *u_new, double *v_new, double *info, int nthreads, double *work) {
    const size_t per_thread = step2d16_work_per_thread(n);
    const size_t rows_at = (size_t)(n + 1) * (2 * DEP_RING + CARRIERS * SHR_RING + 1);
    result_t total = {OK, -1, 0.0, -1, 0.0, 0.0, 0.0, 0.0, 0.0};
    int used = 1;
    edge_row(n, 0, u, v, u_new, v_new, &total);
    edge_row(n, n, u, v, u_new, v_new, &total);
#pragma omp parallel num_threads(nthreads)
    {
        int t = 0, nt = 1;
#ifdef _OPENMP
        t = omp_get_thread_num();
        nt = omp_get_num_threads();
#endif
        const int rows = n - 1;
        int k0 = 1 + (int)((long)rows * t / nt), k1 = 1 + (int)((long)rows * (t + 1) / nt);
        double *mine = work + (size_t)t * per_thread;
        result_t res = {OK, -1, 0.0, -1, 0.0, 0.0, 0.0, 0.0, 0.0};
        if (k1 > k0)
            band(n, k0, k1, u, v, f, dt, dx, alpha, beta, gamma, max_bound, tol, enforce,
                 u_new, v_new, mine, mine + rows_at, &res);
#pragma omp critical
        {
            used = nt;
            if (res.code != OK && (total.code == OK || res.where < total.where)) {
                total.code = res.code; total.where = res.where; total.value = res.value;
            }
            if (res.nonfinite >= 0 && (total.nonfinite < 0 || res.nonfinite < total.nonfinite)) {
                total.nonfinite = res.nonfinite; total.nf_value = res.nf_value;
            }
            total.du_max = MAX(total.du_max, res.du_max);
            total.dv_max = MAX(total.dv_max, res.dv_max);
            total.top = MAX(total.top, res.top);
            total.vmax = MAX(total.vmax, res.vmax);
        }
    }
    /* the outflow, summed row by row in row order (each band kept its rows' sums) */
    double outflow = 0.0;
    for (int t = 0; t < used; t++) {
        const double *row_out = work + (size_t)t * per_thread + rows_at;
        const int rows = n - 1;
        int k0 = 1 + (int)((long)rows * t / used), k1 = 1 + (int)((long)rows * (t + 1) / used);
        for (int k = k0; k < k1; k++) outflow += row_out[k];
    }
    int code = total.code;
    if (total.nonfinite >= 0) {
        code = NONFINITE; total.where = total.nonfinite; total.value = total.nf_value;
    }
    info[0] = (double)total.where;
    info[1] = code == OK ? 0.0 : total.value;
    info[2] = total.du_max;
    info[3] = total.dv_max;
    info[4] = total.top;
    info[5] = total.vmax;
    info[6] = outflow * dx * dx;
    return code;
}
