/* Main-memory bandwidth of this machine for the roofline lines of docs/performance.md: the
 * STREAM triad a[i] = b[i] + s*c[i] over three 256 MiB f64 arrays (past the host's caches:
 * with 64 MiB arrays it read 83 GB/s, partly from cache), OpenMP threads, best of 10
 * repetitions; bytes counted as 3 streams + the write-allocate read of a (4 × 8 B per
 * element), the way a cache simulator counts our own kernels' misses.
 *   gcc -O2 -fopenmp docs/bandwidth.c -o bandwidth && OMP_NUM_THREADS=2 ./bandwidth      */
#include <omp.h>
#include <stdio.h>
#include <stdlib.h>

int main(void) {
    const size_t n = (size_t)32 << 20; /* 32 Mi elements = 256 MiB per array */
    double *a = malloc(n * sizeof *a), *b = malloc(n * sizeof *b), *c = malloc(n * sizeof *c);
    if (!a || !b || !c) return 1;
#pragma omp parallel for
    for (size_t i = 0; i < n; i++) { a[i] = 0.0; b[i] = 1.0; c[i] = 2.0; }
    double best = 1e30;
    for (int r = 0; r < 10; r++) {
        double t = omp_get_wtime();
#pragma omp parallel for
        for (size_t i = 0; i < n; i++) a[i] = b[i] + 3.0 * c[i];
        t = omp_get_wtime() - t;
        if (t < best) best = t;
    }
    printf("{\"who\": \"triad\", \"threads\": %d, \"bytes_per_second\": %.4e, \"check\": %g}\n",
           omp_get_max_threads(), 4.0 * 8.0 * n / best, a[n / 2]);
    return 0;
}
