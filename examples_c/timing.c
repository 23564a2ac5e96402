/*
 * timing: wall-clock cost of the C path. Times `aero_tunnel_run` on a preset car (the
 * median of several runs) and the per-call cost of a cheap call (`aero_metrics`), so they
 * can be compared with the same scene driven from Rust.
 *
 *   timing [preset] [nx] [particles] [bursts] [repeats] [calls]
 *
 * Prints one line: key=value pairs, times in milliseconds and nanoseconds.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "aero.h"

#define MAX_REPEATS 64

static double now_seconds(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int compare_doubles(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

#define CHECK(call)                                                                      \
    do {                                                                                 \
        AeroStatus status_ = (call);                                                     \
        if (status_ != AERO_OK) {                                                        \
            fprintf(stderr, "%s: %s\n  %s\n", #call, aero_status_string(status_),        \
                    aero_last_error());                                                  \
            goto done;                                                                   \
        }                                                                                \
    } while (0)

int main(int argc, char **argv) {
    const char *preset = argc > 1 ? argv[1] : "f1";
    uint32_t nx = argc > 2 ? (uint32_t)strtoul(argv[2], NULL, 10) : 128u;
    int repeats = argc > 5 ? atoi(argv[5]) : 5;
    long calls = argc > 6 ? atol(argv[6]) : 1000000L;
    long c;
    AeroTunnelDef def = aero_tunnel_def_default();
    AeroModel *model = NULL;
    AeroTunnel *tunnel = NULL;
    AeroMetrics m;
    double times[MAX_REPEATS], start, per_call_ns, drag_sum = 0.0;
    int k, result = 1;

    if (argc > 3) def.particles = (uint32_t)strtoul(argv[3], NULL, 10);
    if (argc > 4) def.bursts = (uint32_t)strtoul(argv[4], NULL, 10);
    if (repeats < 1 || repeats > MAX_REPEATS || calls < 1) {
        fprintf(stderr, "repeats must be within 1..%d and calls at least 1\n", MAX_REPEATS);
        return 2;
    }
    CHECK(aero_model_preset(preset, nx, &model));
    CHECK(aero_tunnel_new(model, &def, &tunnel));
    CHECK(aero_tunnel_run(tunnel)); /* warm-up: caches, worker threads */
    for (k = 0; k < repeats; k++) {
        start = now_seconds();
        CHECK(aero_tunnel_run(tunnel));
        times[k] = 1e3 * (now_seconds() - start);
    }
    qsort(times, (size_t)repeats, sizeof times[0], compare_doubles);

    start = now_seconds();
    for (c = 0; c < calls; c++) {
        CHECK(aero_metrics(tunnel, &m));
        drag_sum += m.drag_force;
    }
    per_call_ns = 1e9 * (now_seconds() - start) / (double)calls;

    printf("path=c preset=%s nx=%u particles=%u bursts=%u repeats=%d run_ms_median=%.3f "
           "run_ms_min=%.3f metrics_call_ns=%.1f drag_force=%.6f\n",
           preset, (unsigned)nx, (unsigned)def.particles, (unsigned)def.bursts, repeats,
           times[repeats / 2], times[0], per_call_ns, drag_sum / (double)calls);
    result = m.drag_force > 0.0 ? 0 : 1;
done:
    aero_tunnel_free(tunnel);
    aero_model_free(model);
    return result;
}
