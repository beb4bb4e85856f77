/* A law for the loop in C that replays a table of commands, one row of n_act = p[0] values per control
 * sample (cp; mem[0]: the next row): the loop's own cost on a given trajectory, for the benchmark and the
 * tests. Not shipped: test support only. */
#include <string.h>

void replay_commands(const double *q, const double *qd, const double *rel, const double *p, const double *cp,
                     double *mem, double *out) {
    (void)q, (void)qd, (void)rel;
    const int n_act = (int)p[0];
    const long long row = (long long)mem[0];
    memcpy(out, cp + row * n_act, sizeof(double) * n_act);
    mem[0] = (double)(row + 1);
}
