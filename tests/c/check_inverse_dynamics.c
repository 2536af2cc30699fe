/* Links the C interface of the pendulum model (`quadtail codegen --c`) and
 * prints its inverse dynamics for the states on stdin, for
 * tests/tests/c_interface.rs to check against the Rust values.
 *
 * stdin: lines of 3N doubles (q, nu, nud). stdout: N doubles per line, then
 * a line `checks ok` when the status codes are as documented. */
#include <math.h>
#include <stdio.h>

#include "pendulum.h"

int main(void) {
    double q[PENDULUM_N], nu[PENDULUM_N], nud[PENDULUM_N], tau[PENDULUM_N];
    for (;;) {
        int i;
        for (i = 0; i < 3 * PENDULUM_N; i++) {
            double *x = i < PENDULUM_N ? &q[i] : i < 2 * PENDULUM_N ? &nu[i - PENDULUM_N] : &nud[i - 2 * PENDULUM_N];
            if (scanf("%lf", x) != 1) break;
        }
        if (i == 0) break;
        if (i != 3 * PENDULUM_N) {
            fprintf(stderr, "a state needs %d numbers, got %d\n", 3 * PENDULUM_N, i);
            return 2;
        }
        if (pendulum_inverse_dynamics(q, nu, nud, tau) != QUADTAIL_OK) {
            fprintf(stderr, "pendulum_inverse_dynamics failed\n");
            return 3;
        }
        for (i = 0; i < PENDULUM_N; i++) printf("%.17g%c", tau[i], i + 1 < PENDULUM_N ? ' ' : '\n');
    }
    /* the solved forward dynamics at the last state, then its refusals */
    double u[PENDULUM_N_INPUTS] = {0}, qdd[PENDULUM_N];
    if (pendulum_forward_dynamics(q, nu, u, qdd) != QUADTAIL_OK || !isfinite(qdd[2])) {
        fprintf(stderr, "pendulum_forward_dynamics failed\n");
        return 4;
    }
    if (pendulum_inverse_dynamics(q, NULL, nud, tau) != QUADTAIL_NULL_POINTER) {
        fprintf(stderr, "a null pointer was not refused\n");
        return 5;
    }
    q[3] = NAN;
    if (pendulum_forward_dynamics(q, nu, u, qdd) != QUADTAIL_NOT_FINITE) {
        fprintf(stderr, "a NaN state was not refused\n");
        return 6;
    }
    printf("checks ok\n");
    return 0;
}
