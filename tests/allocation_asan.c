/* A driver of control/allocation.c alone, for tests/test_allocation.py, which compiles it with
 * -fsanitize=address,undefined: reads problems from the file argv[1] and writes the solver's answers to
 * argv[2], all as float64.
 *
 * Each problem: kind, n, m, then
 *   kind 0 (solve_qp): Q (n x n), c (n), A (m x n), b (m)                  -> outcome, x (n)
 *   kind 1 (allocate): M (n x n), h (n), wanted (n), weights (n), rho, limits (n - 1), a_max
 *                                                                           -> level, a (n), u (n)
 * Sizes are checked against the file before anything is read into buffers of those sizes.
 */
#include <stdio.h>
#include <stdlib.h>

#include "allocation.c"

static double *take(const double **at, const double *end, long count) {
    if (count < 0 || end - *at < count) {
        fprintf(stderr, "allocation_asan: the file ends inside a problem\n");
        exit(2);
    }
    double *out = malloc(sizeof(double) * (count ? count : 1)); /* on the heap: ASan guards its ends */
    for (long i = 0; i < count; ++i) out[i] = (*at)[i];
    *at += count;
    return out;
}

static void solve_one(int kind, int n, int m, const double **at, const double *end, FILE *out) {
    if (kind == 0) {
        double *Q = take(at, end, (long)n * n), *c = take(at, end, n), *A = take(at, end, (long)m * n);
        double *b = take(at, end, m), *x = malloc(sizeof(double) * n);
        for (int i = 0; i < n; ++i) x[i] = 0.0;
        const double outcome = solve_qp(n, m, Q, c, A, b, x);
        fwrite(&outcome, sizeof(double), 1, out);
        fwrite(x, sizeof(double), n, out);
        free(Q), free(c), free(A), free(b), free(x);
        return;
    }
    double *M = take(at, end, (long)n * n), *h = take(at, end, n), *wanted = take(at, end, n);
    double *weights = take(at, end, n), *rho = take(at, end, 1), *limits = take(at, end, n - 1);
    double *a_max = take(at, end, 1), *a = malloc(sizeof(double) * n), *u = malloc(sizeof(double) * n);
    const double level = allocate(n, M, h, wanted, weights, *rho, limits, *a_max, a, u);
    fwrite(&level, sizeof(double), 1, out);
    fwrite(a, sizeof(double), n, out);
    fwrite(u, sizeof(double), n, out);
    free(M), free(h), free(wanted), free(weights), free(rho), free(limits), free(a_max), free(a), free(u);
}

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: allocation_asan PROBLEMS ANSWERS\n");
        return 2;
    }
    FILE *in = fopen(argv[1], "rb"), *out = fopen(argv[2], "wb");
    if (!in || !out) {
        fprintf(stderr, "allocation_asan: cannot open the files\n");
        return 2;
    }
    fseek(in, 0, SEEK_END);
    const long size = ftell(in) / (long)sizeof(double);
    fseek(in, 0, SEEK_SET);
    double *all = malloc(sizeof(double) * (size ? size : 1));
    if (fread(all, sizeof(double), size, in) != (size_t)size) return 2;
    const double *at = all, *end = all + size;
    while (at < end) {
        double *head = take(&at, end, 3);
        const int kind = (int)head[0], n = (int)head[1], m = (int)head[2];
        free(head);
        if (n < 1 || n > 64 || m < 0 || m > 4096 || (kind == 1 && n < 4)) return 2;
        solve_one(kind, n, m, &at, end, out);
    }
    free(all);
    fclose(in);
    return fclose(out) == 0 ? 0 : 2;
}
